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

/// The physics blew up (MuJoCo found a non-finite or huge acceleration and reset the state),
/// for example under a hard push into an object. The episode cannot go on; an evaluation
/// counts it as that trial's failure and goes on with the next.
class SimUnstable : public SimError {
 public:
  using SimError::SimError;
};

}  // namespace cavla
