#include "cavla_common/episode.hpp"

#include <H5Cpp.h>

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "cavla_common/errors.hpp"
#include "cavla_common/json.hpp"
#include "cavla_common/rotation.hpp"

namespace cavla {
namespace {

// HDF5's C++ API prints its own error stack unless told not to; we throw EpisodeError instead.
void silence_hdf5() {
  static const bool once = [] {
    H5::Exception::dontPrint();
    return true;
  }();
  (void)once;
}

template <typename T>
const H5::PredType& native_type();
template <>
const H5::PredType& native_type<double>() {
  return H5::PredType::NATIVE_DOUBLE;
}
template <>
const H5::PredType& native_type<float>() {
  return H5::PredType::NATIVE_FLOAT;
}
template <>
const H5::PredType& native_type<std::uint8_t>() {
  return H5::PredType::NATIVE_UINT8;
}
template <>
const H5::PredType& native_type<std::int32_t>() {
  return H5::PredType::NATIVE_INT32;
}

bool link_exists(const H5::Group& g, const std::string& path) {
  // H5Lexists needs every intermediate group to exist, so walk the path.
  size_t start = 0;
  for (;;) {
    const size_t slash = path.find('/', start);
    const std::string prefix = path.substr(0, slash);
    if (H5Lexists(g.getId(), prefix.c_str(), H5P_DEFAULT) <= 0) return false;
    if (slash == std::string::npos) return true;
    start = slash + 1;
  }
}

std::vector<std::string> member_names(const H5::Group& g) {
  std::vector<std::string> out;
  for (hsize_t i = 0; i < g.getNumObjs(); ++i) out.push_back(g.getObjnameByIdx(i));
  return out;
}

void write_string_attribute(H5::H5Object& obj, const std::string& name, const std::string& value) {
  const H5::StrType type(H5::PredType::C_S1, H5T_VARIABLE);
  H5::Attribute a = obj.createAttribute(name, type, H5::DataSpace(H5S_SCALAR));
  a.write(type, value);
}

template <typename T>
void write_scalar_attribute(H5::H5Object& obj, const std::string& name, T value) {
  H5::Attribute a = obj.createAttribute(name, native_type<T>(), H5::DataSpace(H5S_SCALAR));
  a.write(native_type<T>(), &value);
}

std::optional<std::string> read_string_attribute(const H5::H5Object& obj, const std::string& name) {
  if (!obj.attrExists(name)) return std::nullopt;
  H5::Attribute a = obj.openAttribute(name);
  if (a.getTypeClass() != H5T_STRING) return std::nullopt;
  std::string value;
  a.read(a.getStrType(), value);
  // Fixed-length strings may carry trailing NULs.
  value.erase(std::find(value.begin(), value.end(), '\0'), value.end());
  return value;
}

std::optional<long long> read_integer_attribute(const H5::H5Object& obj, const std::string& name) {
  if (!obj.attrExists(name)) return std::nullopt;
  H5::Attribute a = obj.openAttribute(name);
  const H5T_class_t c = a.getTypeClass();
  if (c != H5T_INTEGER && c != H5T_FLOAT) return std::nullopt;
  if (c == H5T_FLOAT) {
    double v = 0.0;
    a.read(H5::PredType::NATIVE_DOUBLE, &v);
    return static_cast<long long>(v);
  }
  long long v = 0;
  a.read(H5::PredType::NATIVE_LLONG, &v);
  return v;
}

std::string dtype_name(const H5::DataSet& ds) {
  const H5T_class_t c = ds.getTypeClass();
  const size_t bits = ds.getDataType().getSize() * 8;
  if (c == H5T_FLOAT) return "float" + std::to_string(bits);
  if (c == H5T_INTEGER) {
    const bool is_signed = ds.getIntType().getSign() != H5T_SGN_NONE;
    return std::string(is_signed ? "int" : "uint") + std::to_string(bits);
  }
  if (c == H5T_STRING) return "string";
  if (c == H5T_ENUM) return "enum";
  return "other";
}

std::vector<std::size_t> dataset_shape(const H5::DataSet& ds) {
  const H5::DataSpace space = ds.getSpace();
  const int rank = space.getSimpleExtentNdims();
  std::vector<hsize_t> dims(static_cast<size_t>(rank));
  space.getSimpleExtentDims(dims.data());
  return std::vector<std::size_t>(dims.begin(), dims.end());
}

/// Context for error messages: file and demo.
struct Where {
  std::string file;
  std::string demo;
  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    throw EpisodeError(file + ": demo '" + demo + "': key '" + key + "': " + what);
  }
};

template <typename T>
NdArray<T> read_array(const H5::Group& g, const std::string& key, const Where& where) {
  if (!link_exists(g, key)) where.fail(key, "missing key");
  const H5::DataSet ds = g.openDataSet(key);
  NdArray<T> a;
  a.shape = dataset_shape(ds);
  a.data.resize(a.size());
  if (!a.data.empty()) ds.read(a.data.data(), native_type<T>());  // HDF5 converts the element type
  return a;
}

/// Reads a (T, cols) dataset; `cols` < 0 accepts any width. A rank-1 dataset is (T, 1).
RowMatrixXd read_matrix(const H5::Group& g, const std::string& key, Eigen::Index cols, const Where& where) {
  NdArray<double> a = read_array<double>(g, key, where);
  if (a.shape.empty() || a.shape.size() > 2) where.fail(key, "expected a (T, N) array");
  const auto rows = static_cast<Eigen::Index>(a.shape[0]);
  const auto width = a.shape.size() == 2 ? static_cast<Eigen::Index>(a.shape[1]) : 1;
  if (cols >= 0 && width != cols) {
    where.fail(key, "expected " + std::to_string(cols) + " columns, found " + std::to_string(width));
  }
  RowMatrixXd m(rows, width);
  std::copy(a.data.begin(), a.data.end(), m.data());
  return m;
}

std::optional<RowMatrixXd> read_optional_matrix(const H5::Group& g, const std::string& key, Eigen::Index cols,
                                                const Where& where) {
  if (!link_exists(g, key)) return std::nullopt;
  return read_matrix(g, key, cols, where);
}

H5::Group ensure_group(H5::Group& parent, const std::string& name) {
  return link_exists(parent, name) ? parent.openGroup(name) : parent.createGroup(name);
}

template <typename T>
void write_array(H5::Group& g, const std::string& key, const std::vector<std::size_t>& shape, const T* data,
                 bool compress, int decimals = -1) {
  std::vector<hsize_t> dims(shape.begin(), shape.end());
  const H5::DataSpace space(static_cast<int>(dims.size()), dims.data());
  H5::DSetCreatPropList props;
  const bool has_data = std::all_of(dims.begin(), dims.end(), [](hsize_t d) { return d > 0; });
  if (compress && has_data && dims.size() >= 2) {
    std::vector<hsize_t> chunk = dims;
    chunk[0] = 1;  // one frame per chunk: training reads frames, not whole stacks
    props.setChunk(static_cast<int>(chunk.size()), chunk.data());
    if (decimals >= 0) {
      // HDF5's scale-offset filter keeps `decimals` decimal digits; readers decode it transparently.
      H5Pset_scaleoffset(props.getId(), H5Z_SO_FLOAT_DSCALE, decimals);
    } else {
      props.setShuffle();  // byte-shuffling first: multi-byte values compress much better
    }
    props.setDeflate(4);
  }
  const size_t slash = key.rfind('/');
  H5::Group parent = slash == std::string::npos ? g : ensure_group(g, key.substr(0, slash));
  const std::string leaf = slash == std::string::npos ? key : key.substr(slash + 1);
  H5::DataSet ds = parent.createDataSet(leaf, native_type<T>(), space, props);
  if (has_data) ds.write(data, native_type<T>());
}

void write_matrix(H5::Group& g, const std::string& key, const RowMatrixXd& m, Eigen::Index rows, const Where& where) {
  if (m.size() == 0) return;  // absent stays absent
  if (m.rows() != rows) {
    where.fail(key, "has " + std::to_string(m.rows()) + " rows, expected T = " + std::to_string(rows));
  }
  write_array(g, key, {static_cast<size_t>(m.rows()), static_cast<size_t>(m.cols())}, m.data(), false);
}

template <typename T>
void write_images(H5::Group& g, const std::map<std::string, NdArray<T>>& images, const std::string& suffix,
                  Eigen::Index rows, const Where& where, int decimals = -1) {
  for (const auto& [camera, a] : images) {
    const std::string key = "obs/" + camera + suffix;
    if (a.shape.empty() || static_cast<Eigen::Index>(a.shape[0]) != rows) {
      where.fail(key, "first dimension must be T = " + std::to_string(rows));
    }
    if (a.data.size() != a.size()) where.fail(key, "data size does not match its shape");
    write_array(g, key, a.shape, a.data.data(), true, decimals);
  }
}

int demo_index(const std::string& name) {
  const std::string prefix = "demo_";
  if (name.rfind(prefix, 0) != 0) return -1;
  try {
    size_t used = 0;
    const int i = std::stoi(name.substr(prefix.size()), &used);
    return used == name.size() - prefix.size() ? i : -1;
  } catch (const std::exception&) {
    return -1;
  }
}

}  // namespace

void resize_steps(Episode& e, Eigen::Index T, int joints) {
  e.actions = RowMatrixXd::Zero(T, 7);
  e.robot_states.resize(T, 9);
  e.rewards = Eigen::VectorXd::Zero(T);
  e.dones.assign(static_cast<std::size_t>(T), 0);
  e.joint_states.resize(joints > 0 ? T : 0, joints);
  e.gripper_states.resize(T, 2);
  e.ee_pos.resize(T, 3);
  e.ee_ori.resize(T, 3);
  e.ee_states.resize(T, 6);
  e.ee_quat.resize(T, 4);
  e.waypoints.resize(T, 8);
}

void set_step(Episode& e, Eigen::Index t, const Eigen::Isometry3d& X_BE, const Eigen::Vector2d& fingers_m,
              double gripper) {
  const Eigen::Quaterniond q = canonical(Eigen::Quaterniond(X_BE.linear()));
  const Eigen::Vector3d p = X_BE.translation(), r = rotation_vector_from_quaternion(q);
  e.robot_states.row(t) << fingers_m.x(), fingers_m.y(), p.x(), p.y(), p.z(), q.x(), q.y(), q.z(), q.w();
  e.gripper_states.row(t) = fingers_m.transpose();
  e.ee_pos.row(t) = p.transpose();
  e.ee_ori.row(t) = r.transpose();
  e.ee_states.row(t) << p.transpose(), r.transpose();
  e.ee_quat.row(t) << q.w(), q.x(), q.y(), q.z();
  e.waypoints.row(t) << p.transpose(), q.w(), q.x(), q.y(), q.z(), gripper;
}

void set_delta_actions(Episode& e) {
  const Eigen::Index T = e.waypoints.rows();
  e.actions = RowMatrixXd::Zero(T, 7);
  for (Eigen::Index t = 0; t < T; ++t) {
    if (t + 1 < T) {
      const Eigen::Quaterniond q0(e.ee_quat(t, 0), e.ee_quat(t, 1), e.ee_quat(t, 2), e.ee_quat(t, 3));
      const Eigen::Quaterniond q1(e.ee_quat(t + 1, 0), e.ee_quat(t + 1, 1), e.ee_quat(t + 1, 2), e.ee_quat(t + 1, 3));
      const Eigen::Vector3d dp = (e.ee_pos.row(t + 1) - e.ee_pos.row(t)).transpose() / 0.05;
      const Eigen::Vector3d dr = rotation_vector_from_quaternion(q1 * q0.conjugate()) / 0.5;
      e.actions.row(t).head<3>() = dp.cwiseMax(-1.0).cwiseMin(1.0).transpose();
      e.actions.row(t).segment<3>(3) = dr.cwiseMax(-1.0).cwiseMin(1.0).transpose();
    }
    e.actions(t, 6) = e.waypoints(t, 7) > 0.5 ? 1.0 : -1.0;
  }
}

RowMatrixXd derive_waypoints(const RowMatrixXd& ee_pos, const RowMatrixXd& ee_ori, const RowMatrixXd& gripper_states) {
  const Eigen::Index T = ee_pos.rows();
  if (ee_pos.cols() != 3 || ee_ori.cols() != 3 || ee_ori.rows() != T || gripper_states.rows() != T ||
      gripper_states.cols() < 1) {
    throw InvalidArgument("derive_waypoints: expected ee_pos (T,3), ee_ori (T,3), gripper_states (T,2) with equal T");
  }
  constexpr double kMotionThreshold_m = 1e-4;
  // Width between the fingers: LIBERO stores two finger joints, one mirrored (+w/2, -w/2).
  auto width = [&](Eigen::Index t) {
    return gripper_states.cols() >= 2 ? std::abs(gripper_states(t, 0) - gripper_states(t, 1))
                                      : std::abs(gripper_states(t, 0));
  };
  RowMatrixXd w(T, 8);
  double closed = 0.0;
  for (Eigen::Index t = 0; t < T; ++t) {
    // Look one step ahead: the command at t is what the fingers do between t and t+1.
    if (t + 1 < T) {
      const double change = width(t + 1) - width(t);
      if (change < -kMotionThreshold_m) closed = 1.0;
      if (change > kMotionThreshold_m) closed = 0.0;
    }
    const Eigen::Quaterniond q = canonical(quaternion_from_rotation_vector(ee_ori.row(t).transpose()));
    w.row(t) << ee_pos(t, 0), ee_pos(t, 1), ee_pos(t, 2), q.w(), q.x(), q.y(), q.z(), closed;
  }
  return w;
}

// ------------------------------------------------------------------------------------------
// Writer

struct EpisodeWriter::Impl {
  std::string path;
  H5::H5File file;
  H5::Group data;
  int count = 0;
  bool open = false;
  int depth_decimals = -1;
};

EpisodeWriter::EpisodeWriter(const std::string& path, const EpisodeFileInfo& info) : impl_(std::make_unique<Impl>()) {
  silence_hdf5();
  impl_->path = path;
  if (info.depth_decimals) {
    if (*info.depth_decimals < 0 || *info.depth_decimals > 9) {
      throw EpisodeError(path + ": depth_decimals " + std::to_string(*info.depth_decimals) + " is outside 0..9");
    }
    impl_->depth_decimals = *info.depth_decimals;
  }
  try {
    impl_->file = H5::H5File(path, H5F_ACC_TRUNC);
    impl_->data = impl_->file.createGroup("data");
    H5::Group& d = impl_->data;
    write_string_attribute(d, "env_name", info.env_name);
    std::string problem_info = info.problem_info;
    if (problem_info.empty()) {
      problem_info = nlohmann::json{{"language_instruction", info.instruction}}.dump();
    }
    write_string_attribute(d, "problem_info", problem_info);
    write_string_attribute(d, "bddl_file_name", info.bddl_file_name);
    write_string_attribute(d, "bddl_file_content", info.bddl_file_content);
    write_string_attribute(d, "env_args", info.env_args.empty() ? "{}" : info.env_args);
    nlohmann::json cameras = nlohmann::json::array();
    for (const auto& c : info.cameras) {
      c.validate();
      cameras.push_back(to_json(c));
    }
    write_string_attribute(d, "cameras", cameras.dump());
    write_string_attribute(d, "instruction", info.instruction);
    write_string_attribute(d, "cot", info.cot);
    write_string_attribute(d, "task_id", info.task_id);
    impl_->open = true;
  } catch (const H5::Exception& e) {
    throw EpisodeError(path + ": cannot create episode file: " + e.getDetailMsg());
  }
}

EpisodeWriter::~EpisodeWriter() {
  try {
    close();
  } catch (...) {
    // A destructor must not throw; call close() explicitly to see errors.
  }
}

void EpisodeWriter::write(const Episode& e) {
  if (!impl_->open) throw EpisodeError(impl_->path + ": write after close");
  const std::string name = e.name.empty() ? "demo_" + std::to_string(impl_->count) : e.name;
  const Where where{impl_->path, name};
  const Eigen::Index T = e.actions.rows();
  if (T == 0) where.fail("actions", "an episode needs at least one step");
  try {
    if (link_exists(impl_->data, name)) where.fail("", "a demo of this name was already written");
    H5::Group g = impl_->data.createGroup(name);
    write_scalar_attribute<int>(g, "num_samples", static_cast<int>(T));
    if (e.success) write_scalar_attribute<int>(g, "success", *e.success ? 1 : 0);
    if (e.seed) write_string_attribute(g, "seed", std::to_string(*e.seed));
    write_matrix(g, "actions", e.actions, T, where);
    write_matrix(g, "robot_states", e.robot_states, T, where);
    if (e.rewards.size() > 0) {
      if (e.rewards.size() != T) where.fail("rewards", "length must be T = " + std::to_string(T));
      write_array(g, "rewards", {static_cast<size_t>(T)}, e.rewards.data(), false);
    }
    if (!e.dones.empty()) {
      if (static_cast<Eigen::Index>(e.dones.size()) != T)
        where.fail("dones", "length must be T = " + std::to_string(T));
      write_array(g, "dones", {static_cast<size_t>(T)}, e.dones.data(), false);
    }
    write_matrix(g, "obs/joint_states", e.joint_states, T, where);
    write_matrix(g, "obs/gripper_states", e.gripper_states, T, where);
    write_matrix(g, "obs/ee_pos", e.ee_pos, T, where);
    write_matrix(g, "obs/ee_ori", e.ee_ori, T, where);
    write_matrix(g, "obs/ee_states", e.ee_states, T, where);
    write_matrix(g, "obs/ee_quat", e.ee_quat, T, where);
    if (!e.waypoints_derived) write_matrix(g, "waypoints", e.waypoints, T, where);
    write_images(g, e.rgb, "_rgb", T, where);
    write_images(g, e.depth, "_depth", T, where, impl_->depth_decimals);
    write_images(g, e.segmentation, "_seg", T, where);
  } catch (const H5::Exception& x) {
    throw EpisodeError(impl_->path + ": demo '" + name + "': HDF5 write failed: " + x.getDetailMsg());
  }
  ++impl_->count;
}

void EpisodeWriter::close() {
  if (!impl_->open) return;
  impl_->open = false;
  try {
    write_scalar_attribute<int>(impl_->data, "num_demos", impl_->count);
    impl_->data.close();
    impl_->file.close();
  } catch (const H5::Exception& x) {
    throw EpisodeError(impl_->path + ": closing failed: " + x.getDetailMsg());
  }
}

// ------------------------------------------------------------------------------------------
// Reader

struct EpisodeReader::Impl {
  std::string path;
  H5::H5File file;
  H5::Group data;
  EpisodeFileInfo info;
  std::vector<std::string> demos;

  H5::Group demo(const std::string& name) const {
    if (!link_exists(data, name)) {
      throw EpisodeError(path + ": no demo '" + name + "' (the file has " + std::to_string(demos.size()) + ")");
    }
    return data.openGroup(name);
  }
};

EpisodeReader::EpisodeReader(const std::string& path) : impl_(std::make_unique<Impl>()) {
  silence_hdf5();
  impl_->path = path;
  try {
    if (H5::H5File::isHdf5(path) <= 0) throw EpisodeError(path + ": not an HDF5 file");
  } catch (const H5::Exception&) {
    throw EpisodeError(path + ": cannot open (missing or unreadable)");
  }
  try {
    impl_->file = H5::H5File(path, H5F_ACC_RDONLY);
    if (!link_exists(impl_->file, "data")) throw EpisodeError(path + ": missing group 'data'");
    impl_->data = impl_->file.openGroup("data");
    const H5::Group& d = impl_->data;
    EpisodeFileInfo& info = impl_->info;
    info.env_name = read_string_attribute(d, "env_name").value_or("");
    info.problem_info = read_string_attribute(d, "problem_info").value_or("");
    info.bddl_file_name = read_string_attribute(d, "bddl_file_name").value_or("");
    info.bddl_file_content = read_string_attribute(d, "bddl_file_content").value_or("");
    info.env_args = read_string_attribute(d, "env_args").value_or("");
    info.cot = read_string_attribute(d, "cot").value_or("");
    info.task_id = read_string_attribute(d, "task_id").value_or("");
    info.instruction = read_string_attribute(d, "instruction").value_or("");
    if (info.instruction.empty() && !info.problem_info.empty()) {
      const auto j = nlohmann::json::parse(info.problem_info, nullptr, false);
      if (j.is_object() && j.contains("language_instruction") && j["language_instruction"].is_string()) {
        info.instruction = j["language_instruction"].get<std::string>();
      }
    }
    if (const auto cams = read_string_attribute(d, "cameras")) {
      const auto j = nlohmann::json::parse(*cams, nullptr, false);
      if (!j.is_array()) throw EpisodeError(path + ": attribute 'data.cameras' is not a JSON list");
      for (const auto& c : j) {
        try {
          info.cameras.push_back(camera_from_json(c));
        } catch (const InvalidArgument& x) {
          throw EpisodeError(path + ": attribute 'data.cameras': " + x.what());
        }
      }
    }
    std::vector<std::pair<int, std::string>> demos;
    for (const auto& n : member_names(d)) {
      const int i = demo_index(n);
      if (i >= 0) demos.emplace_back(i, n);
    }
    std::sort(demos.begin(), demos.end());
    for (const auto& p : demos) impl_->demos.push_back(p.second);
    info.num_demos =
        static_cast<int>(read_integer_attribute(d, "num_demos").value_or(static_cast<long long>(demos.size())));
  } catch (const H5::Exception& x) {
    throw EpisodeError(path + ": cannot read episode file: " + x.getDetailMsg());
  }
}

EpisodeReader::~EpisodeReader() = default;

const EpisodeFileInfo& EpisodeReader::info() const { return impl_->info; }
const std::vector<std::string>& EpisodeReader::demo_names() const { return impl_->demos; }
const std::string& EpisodeReader::path() const { return impl_->path; }

Episode EpisodeReader::read(std::size_t index) const {
  if (index >= impl_->demos.size()) {
    throw EpisodeError(impl_->path + ": demo index " + std::to_string(index) + " out of range (the file has " +
                       std::to_string(impl_->demos.size()) + " demos)");
  }
  return read(impl_->demos[index]);
}

int EpisodeReader::length(const std::string& demo_name) const {
  const Where where{impl_->path, demo_name};
  try {
    const H5::Group g = impl_->demo(demo_name);
    if (!link_exists(g, "actions")) where.fail("actions", "missing key");
    return static_cast<int>(dataset_shape(g.openDataSet("actions")).at(0));
  } catch (const H5::Exception& x) {
    where.fail("actions", "HDF5 read failed: " + x.getDetailMsg());
  }
}

Episode EpisodeReader::read(const std::string& demo_name) const {
  const Where where{impl_->path, demo_name};
  Episode e;
  e.name = demo_name;
  try {
    const H5::Group g = impl_->demo(demo_name);
    e.actions = read_matrix(g, "actions", -1, where);
    const Eigen::Index T = e.actions.rows();
    auto check_rows = [&](const RowMatrixXd& m, const std::string& key) {
      if (m.size() > 0 && m.rows() != T) {
        where.fail(key, "has " + std::to_string(m.rows()) + " rows but actions has T = " + std::to_string(T));
      }
    };
    if (auto m = read_optional_matrix(g, "obs/joint_states", -1, where)) e.joint_states = *m;
    e.gripper_states = read_matrix(g, "obs/gripper_states", -1, where);
    e.ee_pos = read_matrix(g, "obs/ee_pos", 3, where);
    auto ori = read_optional_matrix(g, "obs/ee_ori", 3, where);
    auto quat = read_optional_matrix(g, "obs/ee_quat", 4, where);
    if (!ori && !quat) where.fail("obs/ee_ori", "missing key (and no obs/ee_quat to derive it from)");
    if (ori) e.ee_ori = *ori;
    if (quat) e.ee_quat = *quat;
    if (!ori) {  // derive the axis-angle form from the quaternions
      e.ee_ori.resize(T, 3);
      for (Eigen::Index t = 0; t < e.ee_quat.rows(); ++t) {
        const auto q = checked_unit_quaternion(
            Eigen::Quaterniond(e.ee_quat(t, 0), e.ee_quat(t, 1), e.ee_quat(t, 2), e.ee_quat(t, 3)),
            where.file + ": demo '" + demo_name + "': obs/ee_quat row " + std::to_string(t));
        e.ee_ori.row(t) = rotation_vector_from_quaternion(q).transpose();
      }
    }
    if (auto m = read_optional_matrix(g, "obs/ee_states", -1, where)) e.ee_states = *m;
    if (auto m = read_optional_matrix(g, "robot_states", -1, where)) e.robot_states = *m;
    if (link_exists(g, "rewards")) {
      const auto r = read_array<double>(g, "rewards", where);
      e.rewards = Eigen::Map<const Eigen::VectorXd>(r.data.data(), static_cast<Eigen::Index>(r.data.size()));
      if (e.rewards.size() != T) where.fail("rewards", "length differs from T = " + std::to_string(T));
    }
    if (link_exists(g, "dones")) {
      e.dones = read_array<std::uint8_t>(g, "dones", where).data;
      if (static_cast<Eigen::Index>(e.dones.size()) != T)
        where.fail("dones", "length differs from T = " + std::to_string(T));
    }
    check_rows(e.joint_states, "obs/joint_states");
    check_rows(e.gripper_states, "obs/gripper_states");
    check_rows(e.ee_pos, "obs/ee_pos");
    check_rows(e.ee_ori, "obs/ee_ori");
    check_rows(e.ee_quat, "obs/ee_quat");
    check_rows(e.ee_states, "obs/ee_states");
    check_rows(e.robot_states, "robot_states");

    if (auto w = read_optional_matrix(g, "waypoints", 8, where)) {
      e.waypoints = *w;
      check_rows(e.waypoints, "waypoints");
      for (Eigen::Index t = 0; t < T; ++t) {
        // Validates every quaternion and gripper value; errors name the row.
        (void)Waypoint::from_row(e.waypoints.row(t).transpose(), 0.0,
                                 where.file + ": demo '" + demo_name + "': waypoints row " + std::to_string(t));
      }
    } else {
      e.waypoints = derive_waypoints(e.ee_pos, e.ee_ori, e.gripper_states);
      e.waypoints_derived = true;
    }

    if (link_exists(g, "obs")) {
      for (const auto& key : member_names(g.openGroup("obs"))) {
        auto ends_with = [&](const std::string& s) {
          return key.size() > s.size() && key.compare(key.size() - s.size(), s.size(), s) == 0;
        };
        auto check_frames = [&](const std::vector<std::size_t>& shape, size_t rank) {
          if (shape.size() != rank || static_cast<Eigen::Index>(shape[0]) != T) {
            where.fail("obs/" + key,
                       "expected " + std::to_string(rank) + " dimensions with T = " + std::to_string(T) + " frames");
          }
        };
        if (ends_with("_rgb")) {
          auto a = read_array<std::uint8_t>(g, "obs/" + key, where);
          check_frames(a.shape, 4);
          e.rgb[key.substr(0, key.size() - 4)] = std::move(a);
        } else if (ends_with("_depth")) {
          auto a = read_array<float>(g, "obs/" + key, where);
          check_frames(a.shape, 3);
          e.depth[key.substr(0, key.size() - 6)] = std::move(a);
        } else if (ends_with("_seg")) {
          auto a = read_array<std::int32_t>(g, "obs/" + key, where);
          check_frames(a.shape, 3);
          e.segmentation[key.substr(0, key.size() - 4)] = std::move(a);
        }
      }
    }
    if (auto s = read_integer_attribute(g, "success")) e.success = *s != 0;
    if (auto s = read_string_attribute(g, "seed")) e.seed = std::stoull(*s);
  } catch (const H5::Exception& x) {
    throw EpisodeError(impl_->path + ": demo '" + demo_name + "': HDF5 read failed: " + x.getDetailMsg());
  }
  return e;
}

std::vector<DatasetEntry> EpisodeReader::keys(const std::string& demo_name) const {
  std::vector<DatasetEntry> out;
  try {
    const H5::Group g = impl_->demo(demo_name);
    // Depth-first over groups, so nested keys come out as "obs/agentview_rgb".
    std::vector<std::pair<H5::Group, std::string>> stack{{g, ""}};
    while (!stack.empty()) {
      auto [group, prefix] = stack.back();
      stack.pop_back();
      for (const auto& name : member_names(group)) {
        const std::string key = prefix + name;
        if (group.childObjType(name) == H5O_TYPE_GROUP) {
          stack.emplace_back(group.openGroup(name), key + "/");
        } else if (group.childObjType(name) == H5O_TYPE_DATASET) {
          const H5::DataSet ds = group.openDataSet(name);
          out.push_back({key, dataset_shape(ds), dtype_name(ds)});
        }
      }
    }
  } catch (const H5::Exception& x) {
    throw EpisodeError(impl_->path + ": demo '" + demo_name + "': HDF5 read failed: " + x.getDetailMsg());
  }
  std::sort(out.begin(), out.end(), [](const DatasetEntry& a, const DatasetEntry& b) { return a.key < b.key; });
  return out;
}

namespace {
/// Copies image `step` of a (T, H, W[, C]) stack.
template <class T>
Image<T> stack_slice(const NdArray<T>& stack, int step) {
  const int h = static_cast<int>(stack.shape.at(1)), w = static_cast<int>(stack.shape.at(2));
  const int c = stack.shape.size() > 3 ? static_cast<int>(stack.shape[3]) : 1;
  Image<T> out(w, h, c);
  const auto begin = stack.data.begin() + static_cast<long>(step) * w * h * c;
  std::copy(begin, begin + static_cast<long>(w) * h * c, out.data.begin());
  return out;
}
}  // namespace

CameraModel recorded_camera(const EpisodeFileInfo& info, const Episode& e, const std::string& name, int step) {
  const CameraModel* camera = nullptr;
  std::string names;
  for (const auto& c : info.cameras) {
    if (c.name == name) camera = &c;
    names += (names.empty() ? "" : ", ") + c.name;
  }
  if (camera == nullptr) {
    throw InvalidArgument("unknown camera '" + name + "' (the file has: " + (names.empty() ? "none" : names) + ")");
  }
  if (step < 0 || step >= e.length()) {
    throw InvalidArgument(e.name + ": step " + std::to_string(step) + " is out of range (" +
                          std::to_string(e.length()) + " steps)");
  }
  CameraModel cam = *camera;
  if (cam.X_EC && e.waypoints.rows() > step) cam.X_BC = recorded_pose(e, step) * *cam.X_EC;
  return cam;
}

Eigen::Isometry3d recorded_pose(const Episode& e, int step) {
  if (step < 0 || step >= e.waypoints.rows()) {
    throw InvalidArgument(e.name + ": step " + std::to_string(step) + " is out of range (" +
                          std::to_string(e.waypoints.rows()) + " waypoints)");
  }
  const Eigen::RowVectorXd w = e.waypoints.row(step);
  Eigen::Isometry3d X_BE = Eigen::Isometry3d::Identity();
  X_BE.linear() = Eigen::Quaterniond(w(3), w(4), w(5), w(6)).normalized().toRotationMatrix();
  X_BE.translation() = w.head<3>().transpose();
  return X_BE;
}

RgbdFrame recorded_frame(const Episode& e, const std::string& camera, int step) {
  if (!e.depth.count(camera) && !e.rgb.count(camera)) {
    throw InvalidArgument(e.name + ": no image of camera '" + camera + "'");
  }
  if (step < 0 || step >= e.length()) {
    throw InvalidArgument(e.name + ": step " + std::to_string(step) + " is out of range (" +
                          std::to_string(e.length()) + " steps)");
  }
  RgbdFrame f;
  f.camera = camera;
  if (e.depth.count(camera)) f.depth = stack_slice(e.depth.at(camera), step);  // LIBERO files have none
  if (e.rgb.count(camera)) f.rgb = stack_slice(e.rgb.at(camera), step);
  if (e.segmentation.count(camera)) f.segmentation = stack_slice(e.segmentation.at(camera), step);
  return f;
}

}  // namespace cavla
