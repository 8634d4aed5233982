#pragma once
/// @file errors.hpp
/// cavla_sim's exception: bad input to the bench (unsupported objects or predicates, empty
/// regions, placements that cannot be sampled, unknown cameras, no rendering backend).

#include <cavla_common/errors.hpp>

namespace cavla {

class SimError : public InvalidArgument {
 public:
  using InvalidArgument::InvalidArgument;
};

}  // namespace cavla
