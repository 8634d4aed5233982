#include "learned_policy.hpp"

#include "task_roi.hpp"

#include <cavla_common/task.hpp>
#include <cavla_core/policy.hpp>
#include <cavla_roi/cloud_detector.hpp>
#include <cavla_roi/entities.hpp>
#include <cavla_roi/tracker.hpp>
#include <cavla_sim/simulation.hpp>
#include <cavla_waypoints/smoother.hpp>

namespace cavla::cli {

namespace {

class LearnedPolicy : public Policy {
 public:
  LearnedPolicy(const BenchSetup& setup, const std::string& checkpoint, const std::string& catalog,
                const std::string& lexicon)
      : robot_(setup.robot),
        policy_(CavlaPolicy::load(checkpoint)),
        catalog_(AppearanceCatalog::load(catalog)),
        extractor_(Lexicon::load(lexicon)),
        smoother_(setup.robot),
        name_("checkpoint:" + checkpoint) {}

  std::string name() const override { return name_; }

  void reset(const TaskSpec& task, const Simulation&) override {
    // Once per task: entities, narrative, and a fresh ROI tracker.
    const Entities e = extractor_.extract(task.language, Vocabulary::from_task(task));
    NarrativeContext context;
    for (const auto& x : e.objects) context.objects.push_back(x.span.text);
    for (const auto& x : e.locations) context.locations.push_back(x.span.text);
    task_ = TaskContext{task.language, narrator_.narrate(task.language, context), std::nullopt};
    const ModelOptions& m = policy_.info().model;
    RoiOptions options;
    options.grid_rows = options.grid_cols = m.static_grid;
    roi_ = std::make_unique<TaskRoi>(catalog_, robot_, entity_instances(e, task), instance_types(task), options);
    policy_.set_task(task_);
  }

  PolicyCommand act(const Observation& obs, const Simulation& sim) override {
    const ModelOptions& m = policy_.info().model;
    PolicyInput in;
    in.robot = obs.robot;
    for (const auto& [name, frame] : obs.frames) {
      in.frames[name] = frame;
      // The bench's calibration: a real robot has its cameras' models too.
      in.cameras[name] = sim.camera_model(name, frame.rgb.width, frame.rgb.height);
    }
    const auto frame = in.frames.find(m.static_camera);
    if (m.use_roi && frame != in.frames.end()) {
      task_.roi_weights = roi_->step(frame->second, in.cameras.at(m.static_camera), obs.robot.q).roi.patch_weights;
    }
    const ActionChunk chunk = policy_.act(in, task_);
    // Closed loop: each step's chunk replaces the running trajectory, from the measured state.
    SmoothingRequest request;
    const Eigen::VectorXd zero = Eigen::VectorXd::Zero(obs.robot.q.size());
    request.current = SmoothingRequest::joint_state(obs.robot.q, obs.robot.dq, zero, chunk.waypoints.front().gripper);
    request.chunk = chunk;
    request.options.max_time_scale = 4.0;
    const SmoothingResult r = smoother_.smooth(request);
    PolicyCommand cmd;
    if (r.ok()) cmd.trajectory = r.trajectory;  // else the controller keeps what it has (and holds at its end)
    cmd.gripper_width_m = chunk.waypoints.front().gripper >= 0.5 ? 0.0 : robot_.gripper_max_width_m();
    return cmd;
  }

  bool finished() const override { return false; }
  std::string failure() const override { return ""; }

 private:
  const RobotModel& robot_;
  CavlaPolicy policy_;
  AppearanceCatalog catalog_;
  EntityExtractor extractor_;
  Decomposer narrator_;
  WaypointSmoother smoother_;
  std::string name_;
  TaskContext task_;
  std::unique_ptr<TaskRoi> roi_;
};

}  // namespace

PolicyFactory learned_policy_factory(const std::string& checkpoint, const std::string& catalog_path,
                                     const std::string& lexicon_path) {
  CavlaPolicy::load(checkpoint);  // a bad checkpoint fails here, before any episode
  return [=](const BenchSetup& setup) -> std::unique_ptr<Policy> {
    return std::make_unique<LearnedPolicy>(setup, checkpoint, catalog_path, lexicon_path);
  };
}

RowMatrixXd predict_waypoints(const std::string& checkpoint, const EpisodeFileInfo& info, const Episode& e,
                              const RobotModel& robot, const std::string& catalog_path,
                              const std::string& lexicon_path) {
  CavlaPolicy policy = CavlaPolicy::load(checkpoint);
  const ModelOptions& m = policy.info().model;
  if (info.bddl_file_content.empty()) throw InvalidArgument("the episode has no BDDL task (its entities name the ROI)");
  const TaskSpec task = parse_bddl(info.bddl_file_content, info.bddl_file_name);
  const Entities entities =
      EntityExtractor(Lexicon::load(lexicon_path)).extract(task.language, Vocabulary::from_task(task));
  NarrativeContext context;
  for (const auto& x : entities.objects) context.objects.push_back(x.span.text);
  for (const auto& x : entities.locations) context.locations.push_back(x.span.text);
  TaskContext ctx{task.language, Decomposer().narrate(task.language, context), std::nullopt};
  const AppearanceCatalog catalog = AppearanceCatalog::load(catalog_path);
  RoiOptions options;
  options.grid_rows = options.grid_cols = m.static_grid;
  TaskRoi roi(catalog, robot, entity_instances(entities, task), instance_types(task), options);
  RowMatrixXd out = e.waypoints;
  for (int t = 0; t + 1 < e.length(); ++t) {
    const PolicyInput in = recorded_input(info, e, m.cameras, t);
    if (m.use_roi) {
      ctx.roi_weights =
          roi.step(in.frames.at(m.static_camera), in.cameras.at(m.static_camera), in.robot.q).roi.patch_weights;
    }
    const Waypoint p = policy.act(in, ctx).waypoints.front();
    const Eigen::Quaterniond q(p.X_BE.linear());
    out.row(t + 1) << p.X_BE.translation().x(), p.X_BE.translation().y(), p.X_BE.translation().z(), q.w(), q.x(), q.y(),
        q.z(), p.gripper;
  }
  return out;
}

}  // namespace cavla::cli
