#pragma once
/// @file scene.hpp
/// Scenes of the MuJoCo bench, generated as MJCF from a BDDL TaskSpec: a table, primitive
/// objects from the catalog (configs/sim/objects.yaml) placed by sampling the BDDL `:ranges`
/// with a seed, flat target areas, and the static cameras of the camera config.
///
/// @code
///   const auto catalog = cavla::Catalog::load("configs/sim/objects.yaml");
///   const auto scene = cavla::build_scene(task, catalog, cameras, seed);  // scene.mjcf
/// @endcode
///
/// With a RobotModel, the arm of its URDF stands at the base frame's origin: capsule links,
/// finger pads, torque motors on the arm joints and force-limited servos on the fingers. Wrist
/// cameras (with an `X_EC`) are mounted on its TCP.

#include <Eigen/Geometry>
#include <array>
#include <cavla_common/task.hpp>
#include <cavla_common/types.hpp>
#include <cavla_waypoints/robot_model.hpp>
#include <cstdint>
#include <string>
#include <vector>

namespace cavla {

/// One object type of the catalog.
struct ObjectType {
  std::string type;
  std::string shape;       ///< "box", "cylinder" or "basket" (an open box)
  Eigen::Vector3d size_m;  ///< full extents (cylinder: diameter, diameter, height)
  double mass_kg = 0.1;
  std::array<double, 4> rgba{};
  std::string grasp;  ///< "top" or "none"
};

/// A flat coloured area of the table.
struct AreaType {
  std::string type;
  Eigen::Vector2d size_m;
  std::array<double, 4> rgba{};
};

struct Catalog {
  std::vector<ObjectType> objects;
  std::vector<AreaType> areas;
  Eigen::Vector2d table_size_m{0.8, 1.2};
  Eigen::Vector2d table_centre_m{0.55, 0.0};  ///< BDDL region frame origin in the base frame
  std::array<double, 4> table_rgba{0.6, 0.5, 0.4, 1.0};

  /// Loads and validates a catalog YAML (every key checked).
  static Catalog load(const std::string& path);
  const ObjectType* find_object(const std::string& type) const;
  const AreaType* find_area(const std::string& type) const;
  /// "a, b, c": the supported object and area types, for error messages.
  std::string supported() const;
};

/// An object instance where the sampler put it.
struct PlacedObject {
  std::string name;  ///< BDDL instance name, also the MJCF body name
  std::string type;
  Eigen::Isometry3d X_BO = Eigen::Isometry3d::Identity();  ///< body frame at the object's base centre
  std::string shape;                                       ///< catalog shape, or "area" for a flat target area
  Eigen::Vector3d size_m;                                  ///< full extents (an area's height is 1 mm)
  std::string grasp;                                       ///< "top" or "none"
};

struct Scene {
  std::string mjcf;
  std::vector<PlacedObject> objects;
  std::vector<CameraModel> cameras;
  Eigen::Vector2d table_centre_m = Eigen::Vector2d::Zero();  ///< origin of BDDL table regions, base frame
  // The arm's MJCF names (empty without a robot).
  std::vector<std::string> arm_joints;     ///< in chain order
  std::vector<std::string> finger_joints;  ///< prismatic, 0 = closed
  std::vector<std::string> finger_pads;    ///< geoms that touch a grasped object
};

/// A goal atom the bench can check and the expert can achieve.
struct GoalAtom {
  std::string predicate;  ///< "On" or "In"
  std::string object;     ///< the object that must be moved
  std::string location;   ///< an object, area or region
  std::string text;       ///< "(On soda_can_1 green_area_1)"
};

/// The atoms of the task's goal, which must be a conjunction of On and In. Throws SimError
/// naming the atom and listing what is supported otherwise.
std::vector<GoalAtom> goal_atoms(const TaskSpec& task);

/// Builds the scene of `task`. Throws SimError, listing what is supported, for fixtures other
/// than floor/table, unknown object types, predicates other than On in :init, goals other
/// than a conjunction of On and In, regions with no
/// or empty ranges, wrist cameras without an arm, and placements that still overlap after
/// `max_tries` samples.
Scene build_scene(const TaskSpec& task, const Catalog& catalog, const std::vector<CameraModel>& cameras,
                  std::uint64_t seed, const RobotModel* robot = nullptr, int max_tries = 200);

}  // namespace cavla
