#pragma once
/// @file json.hpp
/// JSON forms (nlohmann::json) of the common types, as printed by the command line and stored
/// in the `cameras` attribute of episode files. Field names are part of the contract.

#include <nlohmann/json.hpp>

#include "cavla_common/episode.hpp"
#include "cavla_common/task.hpp"
#include "cavla_common/types.hpp"

namespace cavla {

/// {"xyz": [x, y, z], "quat_wxyz": [w, x, y, z]}
nlohmann::json pose_to_json(const Eigen::Isometry3d& X);
/// Inverse of pose_to_json; throws InvalidArgument naming `what` on a bad shape or quaternion.
Eigen::Isometry3d pose_from_json(const nlohmann::json& j, const std::string& what);

nlohmann::json to_json(const CameraModel& camera);
/// Validates the camera (CameraModel::validate). Throws InvalidArgument on missing fields.
CameraModel camera_from_json(const nlohmann::json& j);

nlohmann::json to_json(const Condition& condition);
nlohmann::json to_json(const TaskSpec& task);

}  // namespace cavla
