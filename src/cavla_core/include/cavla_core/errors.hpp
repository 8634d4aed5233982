#pragma once
/// @file errors.hpp
/// The policy package's exception: bad input and misuse (configs, checkpoints, observations).

#include <cavla_common/errors.hpp>

namespace cavla {

class CoreError : public InvalidArgument {
 public:
  using InvalidArgument::InvalidArgument;
};

}  // namespace cavla
