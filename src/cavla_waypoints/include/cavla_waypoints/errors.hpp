#pragma once
/// @file errors.hpp
/// cavla_waypoints' exception: misuse and bad input (NaN waypoints, empty chunks, limits <= 0,
/// a robot config that does not match its URDF). Expected outcomes (an unreachable pose, an
/// infeasible chunk, a planner timeout) are statuses, never exceptions.

#include <cavla_common/errors.hpp>

namespace cavla {

/// Thrown by cavla_waypoints on bad input. It is a cavla::InvalidArgument, so a caller that
/// catches cavla::Error sees it too.
class WaypointsError : public InvalidArgument {
 public:
  using InvalidArgument::InvalidArgument;
};

}  // namespace cavla
