#include "cavla_sim/scene.hpp"

#include <cavla_common/config.hpp>
#include <cmath>
#include <functional>
#include <random>
#include <sstream>

#include "arm_mjcf.hpp"
#include "cavla_sim/errors.hpp"

namespace cavla {
namespace {

using detail::num;
using detail::vec;

std::array<double, 4> rgba_of(const ConfigNode& n) {
  const auto v = n.get<std::vector<double>>("rgba");
  if (v.size() != 4) n.fail("rgba", "expected 4 values in [0, 1]");
  for (double c : v) {
    if (!(c >= 0.0 && c <= 1.0)) n.fail("rgba", "values must be in [0, 1]");
  }
  return {v[0], v[1], v[2], v[3]};
}

Eigen::VectorXd positive_vector(const ConfigNode& n, const std::string& key, size_t count) {
  const auto v = n.get<std::vector<double>>(key);
  if (v.size() != count) n.fail(key, "expected " + std::to_string(count) + " values");
  Eigen::VectorXd out(static_cast<Eigen::Index>(count));
  for (size_t i = 0; i < count; ++i) {
    if (!(v[i] > 0.0 && v[i] < 10.0)) n.fail(key, "values must be in (0, 10) m");
    out(static_cast<Eigen::Index>(i)) = v[i];
  }
  return out;
}

std::string rgba(const std::array<double, 4>& c) {
  return num(c[0]) + " " + num(c[1]) + " " + num(c[2]) + " " + num(c[3]);
}

bool is_table_fixture(const std::string& type) { return type == "floor" || type == "table" || type == "main_table"; }

}  // namespace

Catalog Catalog::load(const std::string& path) {
  const ConfigNode root = ConfigNode::load_file(path);
  Catalog c;
  for (const ConfigNode& n : root.child("objects").elements()) {
    ObjectType o;
    o.type = n.get<std::string>("type");
    o.shape = n.get_choice("shape", {"box", "cylinder", "basket"});
    o.size_m = positive_vector(n, "size", 3);
    o.mass_kg = n.get_in<double>("mass_kg", 1e-3, 100.0);
    o.rgba = rgba_of(n);
    o.grasp = n.get_choice("grasp", {"top", "none"});
    n.finish();
    if (c.find_object(o.type)) n.fail("type", "object type '" + o.type + "' is defined twice");
    c.objects.push_back(o);
  }
  for (const ConfigNode& n : root.child("areas").elements()) {
    AreaType a;
    a.type = n.get<std::string>("type");
    a.size_m = positive_vector(n, "size", 2);
    a.rgba = rgba_of(n);
    n.finish();
    c.areas.push_back(a);
  }
  const ConfigNode table = root.child("table");
  c.table_size_m = positive_vector(table, "size_m", 2);
  const auto centre = table.get<std::vector<double>>("table_centre_m");
  if (centre.size() != 2) table.fail("table_centre_m", "expected [x, y] in metres");
  c.table_centre_m = Eigen::Vector2d(centre[0], centre[1]);
  c.table_rgba = rgba_of(table);
  table.finish();
  root.finish();
  return c;
}

const ObjectType* Catalog::find_object(const std::string& type) const {
  for (const auto& o : objects) {
    if (o.type == type) return &o;
  }
  return nullptr;
}

const AreaType* Catalog::find_area(const std::string& type) const {
  for (const auto& a : areas) {
    if (a.type == type) return &a;
  }
  return nullptr;
}

std::string Catalog::supported() const {
  std::string s;
  for (const auto& o : objects) s += (s.empty() ? "" : ", ") + o.type;
  for (const auto& a : areas) s += ", " + a.type;
  return s;
}

std::vector<GoalAtom> goal_atoms(const TaskSpec& task) {
  std::vector<GoalAtom> atoms;
  std::function<void(const Condition&)> visit = [&](const Condition& c) {
    if (c.kind == Condition::Kind::kAnd) {
      for (const auto& child : c.children) visit(child);
      return;
    }
    if (c.kind != Condition::Kind::kAtom || (c.predicate != "On" && c.predicate != "In") || c.arguments.size() != 2) {
      throw SimError(task.source + ": goal " + c.to_string() +
                     " is not supported (supported: a conjunction of (On OBJECT LOCATION) and (In OBJECT REGION))");
    }
    atoms.push_back({c.predicate, c.arguments[0], c.arguments[1], c.to_string()});
  };
  visit(task.goal);
  return atoms;
}

Scene build_scene(const TaskSpec& task, const Catalog& catalog, const std::vector<CameraModel>& cameras,
                  std::uint64_t seed, const RobotModel* robot, int max_tries) {
  const std::string where = task.source + ": ";
  for (const GoalAtom& g : goal_atoms(task)) {
    if (!task.find_object(g.object)) throw SimError(where + "goal " + g.text + ": '" + g.object + "' is not an object");
  }
  for (const auto& f : task.fixtures) {
    if (!is_table_fixture(f.type)) {
      throw SimError(where + "fixture '" + f.name + "' of type '" + f.type +
                     "' is not supported (supported fixtures: floor, table, main_table)");
    }
  }
  for (const auto& o : task.objects) {
    if (!catalog.find_object(o.type) && !catalog.find_area(o.type)) {
      throw SimError(where + "object '" + o.name + "' has unsupported type '" + o.type +
                     "' (supported: " + catalog.supported() + ")");
    }
  }
  // Placement: every object needs (On OBJECT REGION) with a table region that has ranges.
  struct Slot {
    const Instance* object;
    const Region* region;
  };
  std::vector<Slot> slots;
  for (const auto& c : task.init) {
    if (c.kind != Condition::Kind::kAtom || c.predicate != "On" || c.arguments.size() != 2) {
      throw SimError(where + "init predicate " + c.to_string() +
                     " is not supported (supported in :init: (On OBJECT REGION))");
    }
    const Instance* object = task.find_object(c.arguments[0]);
    const Region* region = task.find_region(c.arguments[1]);
    if (!object) throw SimError(where + "init " + c.to_string() + ": '" + c.arguments[0] + "' is not an object");
    if (!region) throw SimError(where + "init " + c.to_string() + ": '" + c.arguments[1] + "' is not a region");
    if (region->ranges.empty())
      throw SimError(where + "region '" + region->name + "' has no :ranges to place '" + object->name + "' in");
    for (const auto& r : region->ranges) {
      if (!(r[2] >= r[0] && r[3] >= r[1])) {
        throw SimError(where + "region '" + region->name + "' has an empty range (x_min > x_max or y_min > y_max)");
      }
    }
    slots.push_back({object, region});
  }
  for (const auto& o : task.objects) {
    bool placed = false;
    for (const auto& s : slots) placed = placed || s.object->name == o.name;
    if (!placed) throw SimError(where + "object '" + o.name + "' has no (On " + o.name + " REGION) in :init");
  }

  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Scene scene;
  std::vector<Eigen::Vector2d> half_extents;
  for (const Slot& s : slots) {
    const ObjectType* t = catalog.find_object(s.object->type);
    const AreaType* a = catalog.find_area(s.object->type);
    const Eigen::Vector2d half = 0.5 * (t ? Eigen::Vector2d(t->size_m.head<2>()) : a->size_m);
    bool ok = false;
    Eigen::Vector2d p;
    for (int attempt = 0; attempt < max_tries && !ok; ++attempt) {
      const auto& r = s.region->ranges[static_cast<size_t>(u(rng) * s.region->ranges.size()) % s.region->ranges.size()];
      p = catalog.table_centre_m + Eigen::Vector2d(r[0] + u(rng) * (r[2] - r[0]), r[1] + u(rng) * (r[3] - r[1]));
      ok = true;
      for (size_t j = 0; j < scene.objects.size() && ok; ++j) {
        // Flat areas lie under objects; only solid objects exclude each other.
        if (!t || !catalog.find_object(scene.objects[j].type)) continue;
        const Eigen::Vector2d d = (p - scene.objects[j].X_BO.translation().head<2>()).cwiseAbs();
        ok = !((d.array() < (half + half_extents[j]).array() + 0.005).all());
      }
    }
    if (!ok) {
      throw SimError(where + "could not place '" + s.object->name + "' in region '" + s.region->name +
                     "' without overlap after " + std::to_string(max_tries) + " tries (seed " + std::to_string(seed) +
                     ")");
    }
    PlacedObject placed;
    placed.name = s.object->name;
    placed.type = s.object->type;
    placed.X_BO.translation() = Eigen::Vector3d(p.x(), p.y(), 0.0);
    placed.shape = t ? t->shape : "area";
    placed.size_m = t ? t->size_m : Eigen::Vector3d(a->size_m.x(), a->size_m.y(), 0.001);
    placed.grasp = t ? t->grasp : "none";
    scene.objects.push_back(placed);
    half_extents.push_back(half);
  }

  std::ostringstream x;
  x << "<mujoco model=\"" << task.problem_name << "\">\n"
    << "  <compiler autolimits=\"true\" angle=\"radian\"/>\n"
    // Elliptic friction cones with a high impedance ratio: grasped objects do not creep.
    << "  <option timestep=\"0.002\" cone=\"elliptic\" impratio=\"10\"/>\n"
    << "  <statistic extent=\"2\" center=\"0.5 0 0.3\"/>\n"
    << "  <visual><global offwidth=\"1024\" offheight=\"1024\"/><map znear=\"0.005\" zfar=\"10\"/>"
    << "<quality shadowsize=\"1024\" offsamples=\"0\"/></visual>\n"
    << "  <worldbody>\n"
    << "    <light name=\"sun\" pos=\"0.4 0.2 2.5\" dir=\"0 0 -1\" directional=\"true\" castshadow=\"false\" "
       "diffuse=\"0.7 0.7 0.7\"/>\n"
    << "    <geom name=\"ground\" type=\"plane\" pos=\"0 0 -0.75\" size=\"4 4 0.1\" rgba=\"0.35 0.35 0.38 1\"/>\n"
    << "    <body name=\"table\" pos=\"" << num(catalog.table_centre_m.x()) << " " << num(catalog.table_centre_m.y())
    << " -0.025\">\n"
    << "      <geom name=\"table_top\" type=\"box\" size=\"" << num(0.5 * catalog.table_size_m.x()) << " "
    << num(0.5 * catalog.table_size_m.y()) << " 0.025\" rgba=\"" << rgba(catalog.table_rgba) << "\"/>\n"
    << "    </body>\n";
  for (const PlacedObject& o : scene.objects) {
    x << "    <body name=\"" << o.name << "\" pos=\"" << vec(o.X_BO.translation()) << "\">\n";
    if (const AreaType* a = catalog.find_area(o.type)) {
      x << "      <geom type=\"box\" size=\"" << num(0.5 * a->size_m.x()) << " " << num(0.5 * a->size_m.y())
        << " 0.0005\" pos=\"0 0 0.0005\" contype=\"0\" conaffinity=\"0\" rgba=\"" << rgba(a->rgba) << "\"/>\n";
    } else {
      const ObjectType& t = *catalog.find_object(o.type);
      const Eigen::Vector3d h = 0.5 * t.size_m;
      x << "      <freejoint/>\n";
      if (t.shape == "box") {
        x << "      <geom type=\"box\" size=\"" << vec(h) << "\" pos=\"0 0 " << num(h.z()) << "\" mass=\""
          << num(t.mass_kg) << "\" rgba=\"" << rgba(t.rgba) << "\"/>\n";
      } else if (t.shape == "cylinder") {
        // MuJoCo 2.2 finds one contact between a cylinder and a box, so a cylinder standing on
        // the table rocks forever. It stands on a ring of eight small feet instead (spheres,
        // one contact each), 1 mm proud of its base; the cylinder itself takes side contacts.
        x << "      <geom type=\"cylinder\" size=\"" << num(h.x()) << " " << num(h.z() - 0.0005) << "\" pos=\"0 0 "
          << num(h.z() + 0.0005) << "\" mass=\"" << num(t.mass_kg) << "\" rgba=\"" << rgba(t.rgba) << "\"/>\n";
        const double foot = 0.003;
        for (int k = 0; k < 8; ++k) {
          const double a = 2.0 * 3.14159265358979 * k / 8.0, r = h.x() - foot;
          x << "      <geom type=\"sphere\" size=\"" << num(foot) << "\" pos=\"" << num(r * std::cos(a)) << " "
            << num(r * std::sin(a)) << " " << num(foot) << "\" mass=\"0\" group=\"3\"/>\n";
        }
      } else {  // basket: a bottom and four walls, 6 mm thick
        const double w = 0.003, m = t.mass_kg / 5.0;
        x << "      <geom type=\"box\" size=\"" << num(h.x()) << " " << num(h.y()) << " " << num(w) << "\" pos=\"0 0 "
          << num(w) << "\" mass=\"" << num(m) << "\" rgba=\"" << rgba(t.rgba) << "\"/>\n";
        for (int s : {-1, 1}) {
          x << "      <geom type=\"box\" size=\"" << num(w) << " " << num(h.y()) << " " << num(h.z()) << "\" pos=\""
            << num(s * (h.x() - w)) << " 0 " << num(h.z()) << "\" mass=\"" << num(m) << "\" rgba=\"" << rgba(t.rgba)
            << "\"/>\n";
          x << "      <geom type=\"box\" size=\"" << num(h.x()) << " " << num(w) << " " << num(h.z()) << "\" pos=\"0 "
            << num(s * (h.y() - w)) << " " << num(h.z()) << "\" mass=\"" << num(m) << "\" rgba=\"" << rgba(t.rgba)
            << "\"/>\n";
        }
      }
    }
    x << "    </body>\n";
  }
  std::vector<CameraModel> wrist;
  for (const CameraModel& c : cameras) {
    c.validate();
    scene.cameras.push_back(c);
    if (c.X_EC) {
      if (!robot) throw SimError("camera '" + c.name + "' is mounted on the end effector, but the scene has no arm");
      wrist.push_back(c);
    } else {
      x << "    " << detail::camera_element(c, c.X_BC);
    }
  }
  detail::ArmMjcf arm;
  if (robot) {
    arm = detail::arm_mjcf(robot->urdf_path(), robot->base_link(), robot->tip_link(), wrist);
    x << arm.bodies;
  }
  x << "  </worldbody>\n";
  if (robot) x << "  <actuator>\n" << arm.actuators << "  </actuator>\n";
  if (!arm.equality.empty()) x << "  <equality>\n" << arm.equality << "  </equality>\n";
  x << "</mujoco>\n";
  scene.table_centre_m = catalog.table_centre_m;
  scene.arm_joints = arm.arm_joints;
  scene.finger_joints = arm.finger_joints;
  scene.finger_pads = arm.finger_pads;
  scene.mjcf = x.str();
  return scene;
}

}  // namespace cavla
