#include "arm_mjcf.hpp"

#include <urdf_parser/urdf_parser.h>

#include <cavla_waypoints/urdf_pose.hpp>

#include <cavla_common/rotation.hpp>
#include <functional>
#include <sstream>

#include "cavla_sim/errors.hpp"

namespace cavla::detail {
namespace {

std::string pose_attributes(const Eigen::Isometry3d& X) {
  const Eigen::Quaterniond q = canonical(Eigen::Quaterniond(X.linear()));
  return "pos=\"" + vec(X.translation()) + "\" quat=\"" + num(q.w()) + " " + num(q.x()) + " " + num(q.y()) + " " +
         num(q.z()) + "\"";
}

}  // namespace

std::string num(double v) {
  std::ostringstream s;
  s.precision(9);
  s << v;
  return s.str();
}

std::string vec(const Eigen::Vector3d& v) { return num(v.x()) + " " + num(v.y()) + " " + num(v.z()); }

std::string camera_element(const CameraModel& c, const Eigen::Isometry3d& X_parent_C) {
  const Eigen::Matrix3d R = X_parent_C.linear();
  return "<camera name=\"" + c.name + "\" pos=\"" + vec(X_parent_C.translation()) + "\" xyaxes=\"" + vec(R.col(0)) +
         " " + vec(-R.col(1)) + "\" fovy=\"" + num(c.fovy_deg()) + "\"/>\n";
}

ArmMjcf arm_mjcf(const std::string& urdf_path, const std::string& base_link, const std::string& tip_link,
                 const std::vector<CameraModel>& wrist_cameras) {
  const urdf::ModelInterfaceSharedPtr model = urdf::parseURDFFile(urdf_path);
  if (!model) throw SimError(urdf_path + ": not a valid URDF");
  const urdf::LinkConstSharedPtr base = model->getLink(base_link);
  if (!base) throw SimError(urdf_path + ": no link '" + base_link + "'");
  if (!model->getLink(tip_link)) throw SimError(urdf_path + ": no link '" + tip_link + "'");

  ArmMjcf out;
  std::ostringstream b;
  // Arm geoms: contype 2, conaffinity 1 -- they touch the world (type 1) but never each other,
  // as the capsules of neighbouring links overlap by design.
  const std::string arm_contact = "contype=\"2\" conaffinity=\"1\"";
  std::function<void(const urdf::LinkConstSharedPtr&, int)> write_link = [&](const urdf::LinkConstSharedPtr& link,
                                                                             int depth) {
    const std::string indent(static_cast<size_t>(4 + 2 * depth), ' ');
    if (link->inertial && link->inertial->mass > 0.0) {
      const auto& in = *link->inertial;
      const Eigen::Isometry3d X = to_eigen(in.origin);
      b << indent << "  <inertial " << pose_attributes(X) << " mass=\"" << num(in.mass) << "\" diaginertia=\""
        << num(std::max(in.ixx, 1e-7)) << " " << num(std::max(in.iyy, 1e-7)) << " " << num(std::max(in.izz, 1e-7))
        << "\"/>\n";
    }
    const bool finger = link->parent_joint && link->parent_joint->type == urdf::Joint::PRISMATIC;
    int k = 0;
    for (const auto& collision : link->collision_array) {
      if (!collision || !collision->geometry) continue;
      const Eigen::Isometry3d X = to_eigen(collision->origin);
      const std::string name = link->name + "_c" + std::to_string(k++);
      if (collision->geometry->type == urdf::Geometry::CYLINDER) {
        const auto* cyl = static_cast<const urdf::Cylinder*>(collision->geometry.get());
        // A finger's capsule is drawn but does not collide: its pad below is the finger's contact
        // surface. Where both touched a cylinder, the capsule's contact normal (axis to axis)
        // pushed a carried can sideways along the pads.
        b << indent << "  <geom name=\"" << name << "\" type=\"capsule\" size=\"" << num(cyl->radius) << " "
          << num(0.5 * cyl->length) << "\" " << pose_attributes(X) << " "
          << (finger ? std::string("contype=\"0\" conaffinity=\"0\"") : arm_contact)
          << " rgba=\"0.92 0.92 0.94 1\"/>\n";
      } else if (collision->geometry->type == urdf::Geometry::SPHERE) {
        b << indent << "  <geom name=\"" << name << "\" type=\"sphere\" size=\""
          << num(static_cast<const urdf::Sphere*>(collision->geometry.get())->radius) << "\" " << pose_attributes(X)
          << " " << arm_contact << " rgba=\"0.92 0.92 0.94 1\"/>\n";
      } else {
        throw SimError(urdf_path + ": link '" + link->name +
                       "': only cylinder (capsule) and sphere collisions are supported");
      }
      if (finger) {
        // A flat rubber pad as wide as the finger: box-box contact gives a contact patch, where a
        // capsule's line contact lets an object pivot. Its inner face is on the finger joint's
        // zero, so the pads meet closed and stand 2 q apart, the Franka Hand's 80 mm stroke at
        // q = 0.04 (the capsule's surface, 3 mm further in, left 74 mm).
        const Eigen::Vector3d axis(link->parent_joint->axis.x, link->parent_joint->axis.y, link->parent_joint->axis.z);
        const double side = axis.y() >= 0.0 ? 1.0 : -1.0;  // +y opens the left finger
        const Eigen::Vector3d c = X.translation();
        const std::string pad = link->name + "_pad";
        constexpr double kPadHalfThicknessM = 0.004;
        const Eigen::Vector3d p(c.x(), side * kPadHalfThicknessM, c.z());
        b << indent << "  <geom name=\"" << pad << "\" type=\"box\" size=\"0.011 " << num(kPadHalfThicknessM)
          << " 0.017\" pos=\"" << vec(p) << "\" " << arm_contact
          << " condim=\"4\" friction=\"1.5 0.02 0.001\" solref=\"0.005 1\" solimp=\"0.95 0.99 0.001\" solmix=\"100\" "
             "rgba=\"0.2 0.2 "
             "0.2 1\"/>\n";
        out.finger_pads.push_back(pad);
      }
    }
    if (link->name == tip_link) {
      b << indent << "  <site name=\"tcp\" size=\"0.005\" rgba=\"1 0 0 0\"/>\n";
      for (const CameraModel& cam : wrist_cameras) b << indent << "  " << camera_element(cam, *cam.X_EC);
    }
    for (const auto& child : link->child_links) {
      const auto& joint = child->parent_joint;
      const Eigen::Isometry3d X = to_eigen(joint->parent_to_joint_origin_transform);
      b << indent << "  <body name=\"" << child->name << "\" " << pose_attributes(X) << ">\n";
      const std::string axis = num(joint->axis.x) + " " + num(joint->axis.y) + " " + num(joint->axis.z);
      if (joint->type == urdf::Joint::REVOLUTE || joint->type == urdf::Joint::CONTINUOUS) {
        b << indent << "    <joint name=\"" << joint->name << "\" type=\"hinge\" axis=\"" << axis << "\"";
        if (joint->type == urdf::Joint::REVOLUTE && joint->limits) {
          b << " range=\"" << num(joint->limits->lower) << " " << num(joint->limits->upper) << "\"";
        }
        // Armature stands in for the motors' reflected inertia; a little damping for the hold.
        b << " armature=\"0.1\" damping=\"0.5\"/>\n";
        out.arm_joints.push_back(joint->name);
      } else if (joint->type == urdf::Joint::PRISMATIC) {
        b << indent << "    <joint name=\"" << joint->name << "\" type=\"slide\" axis=\"" << axis << "\"";
        if (joint->limits) b << " range=\"" << num(joint->limits->lower) << " " << num(joint->limits->upper) << "\"";
        b << " armature=\"0.1\" damping=\"20\"/>\n";
        out.finger_joints.push_back(joint->name);
      } else if (joint->type != urdf::Joint::FIXED) {
        throw SimError(urdf_path + ": joint '" + joint->name + "' is neither revolute, prismatic nor fixed");
      }
      write_link(child, depth + 1);
      b << indent << "  </body>\n";
    }
  };
  b << "    <body name=\"" << base->name << "\">\n";
  write_link(base, 0);
  b << "    </body>\n";
  out.bodies = b.str();

  std::ostringstream a;
  // The arm is torque-driven by the bench's computed-torque controller (Simulation); the
  // fingers are force-limited position servos, as a parallel gripper is.
  for (const auto& j : out.arm_joints) a << "    <motor name=\"" << j << "_motor\" joint=\"" << j << "\"/>\n";
  // Each finger has a 40 N position servo, and an equality couples them as a parallel
  // gripper's rack does: with independent force-limited fingers a carried object pushes both
  // sideways together.
  for (const auto& j : out.finger_joints) {
    a << "    <position name=\"" << j << "_servo\" joint=\"" << j
      << "\" kp=\"2000\" ctrlrange=\"0 0.04\" forcerange=\"-40 40\"/>\n";
  }
  out.actuators = a.str();
  std::ostringstream e;
  for (std::size_t i = 1; i < out.finger_joints.size(); ++i) {
    e << "    <joint joint1=\"" << out.finger_joints[i] << "\" joint2=\"" << out.finger_joints.front()
      << "\" polycoef=\"0 1 0 0 0\" solref=\"0.004 1\"/>\n";
  }
  out.equality = e.str();
  return out;
}

}  // namespace cavla::detail
