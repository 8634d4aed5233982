#include <gtest/gtest.h>
#include <malloc.h>
#include <torch/script.h>
#include <torch/torch.h>
#include <unistd.h>

#include <cavla_core/model.hpp>
#include <cavla_core/policy.hpp>
#include <cavla_core/training.hpp>
#include <filesystem>
#include <fstream>
#include <random>
#include <thread>

#include "tiny_model.hpp"

namespace fs = std::filesystem;

namespace {

const std::string kEpisode = CAVLA_TEST_DATA_DIR "/episodes/bench/pick_soda_can_green.hdf5";
const std::string kDepthConfig = CAVLA_CONFIG_DIR "/depth/default.yaml";

cavla::ModelOptions tiny() { return cavla::testing::tiny_model(); }

cavla::PolicyBatch random_batch(const cavla::ModelOptions& o, std::int64_t B) {
  cavla::PolicyBatch b;
  for (const auto& cam : o.cameras) {
    b.images[cam] = torch::rand({B, 3, o.image_size, o.image_size});
    b.points[cam] = torch::rand({B, o.depth_points, 3});
  }
  b.has_depth = torch::ones({B, static_cast<std::int64_t>(o.cameras.size())}, torch::kBool);
  b.proprio = torch::randn({B, o.proprio_dims()});
  b.text = torch::randint(4, 20, {B, 12}, torch::kInt64);
  b.text.select(1, 0).fill_(cavla::Tokenizer::kCls);
  b.text.slice(1, 9, 12).fill_(cavla::Tokenizer::kPad);
  return b;
}

/// An untrained network of `o`, its weights drawn from `seed`, in evaluation mode.
cavla::CavlaNet seeded_net(const cavla::ModelOptions& o, std::uint64_t seed) {
  torch::manual_seed(seed);
  cavla::CavlaNet net(o, 20);
  net->eval();
  return net;
}

std::string temp_dir(const std::string& name) {
  const fs::path d = fs::path(::testing::TempDir()) / (name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  return d.string();
}

cavla::PolicyConfig tiny_config(int steps) {
  cavla::PolicyConfig c;
  c.model = tiny();
  c.training.steps = steps;
  c.training.batch = 8;
  c.training.lr = 2e-3;
  c.training.warmup_steps = 20;
  c.training.validate_every = steps;
  c.training.checkpoint_every = steps;
  c.training.threads = 2;
  c.training.shift_px = 0;
  c.training.brightness = c.training.contrast = c.training.saturation = 0.0;
  return c;
}

}  // namespace

TEST(ActionEncoding, RoundTripsWaypointsThroughTheNormalizer) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  X.translation() = Eigen::Vector3d(0.4, -0.1, 0.3);
  const auto a = cavla::encode_waypoint(X, 1.0);
  const cavla::Waypoint w = cavla::decode_waypoint(a, 0.05);
  EXPECT_TRUE(w.X_BE.isApprox(X, 1e-6));
  EXPECT_EQ(w.gripper, 1.0);
  // Relative to a current pose: a few millimetres and degrees away, and back.
  Eigen::Isometry3d X_now = Eigen::Isometry3d::Identity();
  X_now.linear() = Eigen::AngleAxisd(-1.2, Eigen::Vector3d(0, 1, 1).normalized()).toRotationMatrix();
  X_now.translation() = Eigen::Vector3d(0.5, 0.2, 0.25);
  const auto r = cavla::encode_relative_waypoint(X_now, X, 0.0);
  EXPECT_NEAR(r.head<3>().cast<double>().norm(), (X.translation() - X_now.translation()).norm(), 1e-6);
  const cavla::Waypoint w_back = cavla::decode_relative_waypoint(X_now, r, 0.05);
  EXPECT_TRUE(w_back.X_BE.isApprox(X, 1e-5));
  EXPECT_TRUE(cavla::decode_relative_waypoint(X_now, cavla::encode_relative_waypoint(X_now, X_now, 0.0), 0.05)
                  .X_BE.isApprox(X_now, 1e-6));
  Eigen::MatrixXf rows = Eigen::MatrixXf::Random(200, cavla::kActionDims);
  rows.col(9).setConstant(0.5f);  // a constant dimension keeps a unit range
  const cavla::Normalizer n = cavla::Normalizer::fit(rows);
  const Eigen::VectorXf x = rows.row(17).transpose();
  EXPECT_TRUE(n.denormalize(n.normalize(x)).isApprox(x, 1e-5f));
  EXPECT_LE(n.normalize(x).cwiseAbs().maxCoeff(), 1.1f);
  const cavla::Normalizer back = cavla::Normalizer::from_json(n.to_json());
  EXPECT_TRUE(back.q01.isApprox(n.q01));
}

TEST(ActionEncoding, MirrorsPosesAndRelativeMotionsAcrossTheXzPlaneAndBack) {
  const Eigen::Matrix3d M = Eigen::Vector3d(1, -1, 1).asDiagonal();
  const auto mirrored = [&](const Eigen::Isometry3d& X) {
    Eigen::Isometry3d Y = Eigen::Isometry3d::Identity();
    Y.linear() = M * X.rotation() * M;
    Y.translation() = M * X.translation();
    return Y;
  };
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 20; ++i) {  // a seeded sweep of pose pairs
    Eigen::Isometry3d X_now = Eigen::Isometry3d::Identity(), X = Eigen::Isometry3d::Identity();
    X_now.linear() =
        Eigen::AngleAxisd(3.0 * u(rng), Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized()).toRotationMatrix();
    X_now.translation() = Eigen::Vector3d(0.5 + 0.2 * u(rng), 0.3 * u(rng), 0.2 + 0.1 * u(rng));
    X.linear() =
        Eigen::AngleAxisd(3.0 * u(rng), Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized()).toRotationMatrix();
    X.translation() = Eigen::Vector3d(0.5 + 0.2 * u(rng), 0.3 * u(rng), 0.2 + 0.1 * u(rng));
    const auto a = cavla::encode_waypoint(X, 1.0);
    EXPECT_TRUE(cavla::mirror_action(a).isApprox(cavla::encode_waypoint(mirrored(X), 1.0), 1e-6f)) << i;
    EXPECT_TRUE(cavla::mirror_action(cavla::mirror_action(a)).isApprox(a)) << i;
    // A relative action mirrored is the motion between the mirrored poses.
    const auto r = cavla::encode_relative_waypoint(X_now, X, 0.0);
    EXPECT_TRUE(
        cavla::mirror_action(r).isApprox(cavla::encode_relative_waypoint(mirrored(X_now), mirrored(X), 0.0), 1e-5f))
        << i;
    // Proprioception: the pose as an action's, the width kept, the joints back after two mirrors.
    Eigen::VectorXd q(7);
    for (int j = 0; j < 7; ++j) q(j) = 2.0 * u(rng);
    const auto p = cavla::encode_proprio(X_now, 0.05, q);
    const auto m = cavla::mirror_proprio(p);
    EXPECT_TRUE(m.head<9>().isApprox(cavla::encode_waypoint(mirrored(X_now), 0.0).head<9>(), 1e-6f)) << i;
    EXPECT_EQ(m(cavla::kProprioGripperIndex), p(cavla::kProprioGripperIndex));
    EXPECT_FLOAT_EQ(m(cavla::kProprioGripperIndex + 1), -p(cavla::kProprioGripperIndex + 1));
    EXPECT_FLOAT_EQ(m(cavla::kProprioGripperIndex + 2), p(cavla::kProprioGripperIndex + 2));
    EXPECT_TRUE(cavla::mirror_proprio(m).isApprox(p, 1e-6f)) << i;
  }
}

TEST(CavlaNet, DecodesAChunkOfKActionsPerSampleInOnePass) {
  torch::manual_seed(0);
  const cavla::ModelOptions o = tiny();
  cavla::CavlaNet net(o, 20);
  const torch::Tensor out = net->forward(random_batch(o, 3));
  EXPECT_EQ(out.sizes(), (std::vector<std::int64_t>{3, o.chunk, cavla::kActionDims}));
  EXPECT_TRUE(torch::isfinite(out).all().item<bool>());
  // The ablations change the token set, not the output's shape.
  cavla::ModelOptions plain = o;
  plain.use_depth = plain.use_roi = false;
  cavla::CavlaNet baseline(plain, 20);
  EXPECT_EQ(baseline->forward(random_batch(plain, 2)).sizes(), (std::vector<std::int64_t>{2, o.chunk, 10}));
  EXPECT_LT(baseline->parameter_count(), net->parameter_count());
}

TEST(CavlaNet, WithSeveralProposalsReturnsEachSamplesBestScoredOne) {
  cavla::ModelOptions o = tiny();
  o.action_hypotheses = 3;
  cavla::CavlaNet net = seeded_net(o, 0);
  torch::NoGradGuard no_grad;
  const cavla::PolicyBatch b = random_batch(o, 4);
  const cavla::ActionHypotheses h = net->forward_hypotheses(b);
  ASSERT_EQ(h.chunks.sizes(), (std::vector<std::int64_t>{4, 3, o.chunk, cavla::kActionDims}));
  ASSERT_EQ(h.scores.sizes(), (std::vector<std::int64_t>{4, 3}));
  const torch::Tensor out = net->forward(b);
  for (std::int64_t i = 0; i < 4; ++i) {
    const std::int64_t best = h.scores[i].argmax().item<std::int64_t>();
    EXPECT_TRUE(torch::allclose(out[i], h.chunks[i][best], 1e-5, 1e-6)) << i;
  }
  // The proposals are not one chunk three times.
  EXPECT_GT((h.chunks.select(1, 0) - h.chunks.select(1, 1)).abs().max().item<double>(), 1e-3);
}

TEST(HypothesesLoss, PullsOnlyTheProposalNearestTheTargetAndScoresTowardsIt) {
  const torch::Tensor target = torch::zeros({1, 2, cavla::kActionDims});
  cavla::ActionHypotheses h;
  // Proposal 0 is 0.5 off the target everywhere, proposal 1 is 0.1 off.
  h.chunks = torch::stack({torch::full({2, cavla::kActionDims}, 0.5), torch::full({2, cavla::kActionDims}, 0.1)})
                 .unsqueeze(0)
                 .set_requires_grad(true);
  h.scores = torch::zeros({1, 2}).set_requires_grad(true);
  const torch::Tensor loss = cavla::hypotheses_loss(h, target);
  ASSERT_EQ(loss.sizes(), (std::vector<std::int64_t>{1}));
  // 95% of the nearest's L1, 5% of the mean L1, and the cross-entropy of even scores, ln 2.
  EXPECT_NEAR(loss.item<double>(), 0.95 * 0.1 + 0.05 * 0.3 + std::log(2.0), 1e-6);
  loss.sum().backward();
  const torch::Tensor g = h.chunks.grad();
  const double far = g[0][0].abs().max().item<double>(), near = g[0][1].abs().max().item<double>();
  EXPECT_GT(near, 10.0 * far);
  EXPECT_GT(far, 0.0);                                   // the far one is still pulled a little
  EXPECT_LT(h.scores.grad()[0][1].item<double>(), 0.0);  // descending raises the nearest's score
  // One proposal: the chunk's mean L1, what one-chunk training minimizes.
  cavla::ActionHypotheses one;
  one.chunks = h.chunks.detach().narrow(1, 1, 1);
  EXPECT_NEAR(cavla::hypotheses_loss(one, target).item<double>(), 0.1, 1e-6);
}

TEST(TransformerBlock, ComputesItsLastQueryRowsAloneAsTheWholeBlockDoes) {
  // A seeded sweep of sequence lengths, query counts, batches and padding.
  torch::manual_seed(7);
  cavla::TransformerBlock block(32, 2, 64);
  block->eval();
  torch::NoGradGuard no_grad;
  for (int trial = 0; trial < 20; ++trial) {
    const std::int64_t T = torch::randint(2, 40, {1}).item<std::int64_t>();
    const std::int64_t Q = torch::randint(1, T + 1, {1}).item<std::int64_t>();
    const std::int64_t B = torch::randint(1, 4, {1}).item<std::int64_t>();
    const torch::Tensor x = torch::randn({B, T, 32});
    torch::Tensor pad = torch::rand({B, T}).lt(0.3);
    pad.select(1, T - 1).fill_(false);  // every row attends to something
    const torch::Tensor whole = block->forward(x, pad).slice(1, T - Q, T);
    const torch::Tensor rows = block->forward(x, pad, Q);
    ASSERT_EQ(rows.sizes(), whole.sizes()) << "T " << T << " Q " << Q;
    EXPECT_TRUE(torch::allclose(rows, whole, 1e-5, 1e-5))
        << "T " << T << " Q " << Q << " B " << B << ": max difference " << (rows - whole).abs().max().item<float>();
  }
  EXPECT_TRUE(
      torch::allclose(block->forward(torch::ones({1, 3, 32}), {}, 3), block->forward(torch::ones({1, 3, 32}), {})));
  EXPECT_THROW(block->forward(torch::ones({1, 3, 32}), {}, 4), cavla::CoreError);
  EXPECT_THROW(block->forward(torch::ones({1, 3, 32}), {}, -1), cavla::CoreError);
}

TEST(CavlaNet, ActsAlikeLeanAndWithoutTheTextsTrailingPadding) {
  const cavla::ModelOptions o = tiny();
  cavla::CavlaNet net = seeded_net(o, 3);
  torch::NoGradGuard no_grad;
  cavla::PolicyBatch b = random_batch(o, 2);  // its text is padded from token 9 of 12
  b.roi_weights = torch::rand({2, o.static_grid, o.static_grid});
  const torch::Tensor reference = net->forward(b);
  EXPECT_TRUE(torch::allclose(net->forward(b, /*lean=*/true), reference, 1e-5, 1e-5));
  cavla::PolicyBatch trimmed = b;
  trimmed.text = b.text.slice(1, 0, 9);
  const torch::Tensor lean = net->forward(trimmed, /*lean=*/true);
  EXPECT_TRUE(torch::allclose(lean, reference, 1e-5, 1e-5)) << (lean - reference).abs().max().item<float>();
  // Dropping a token that is not padding changes the actions: the comparison can fail.
  trimmed.text = b.text.slice(1, 0, 8);
  EXPECT_FALSE(torch::allclose(net->forward(trimmed, true), reference, 1e-5, 1e-5));
}

TEST(CavlaNet, AFullMaskEqualsNoRoiAndAnEmptyMaskIsNoRoi) {
  const cavla::ModelOptions o = tiny();
  cavla::CavlaNet net = seeded_net(o, 1);
  cavla::PolicyBatch b = random_batch(o, 2);
  torch::NoGradGuard no_grad;
  const torch::Tensor none = net->forward(b);
  b.roi_weights = torch::ones({2, o.static_grid, o.static_grid});
  EXPECT_TRUE(torch::allclose(net->forward(b), none, 1e-6, 1e-6));
  b.roi_weights = torch::zeros({2, o.static_grid, o.static_grid});
  EXPECT_TRUE(torch::allclose(net->forward(b), none, 1e-6, 1e-6));
  b.roi_weights = torch::zeros({2, o.static_grid, o.static_grid});
  b.roi_weights.select(1, 0).fill_(1.0);
  const torch::Tensor pooled = net->forward(b);
  EXPECT_FALSE(torch::allclose(pooled, none, 1e-4, 1e-4));  // a partial mask pools
  b.roi_enabled = torch::tensor({0, 1}, torch::kUInt8).to(torch::kBool);
  const torch::Tensor mixed = net->forward(b);
  EXPECT_TRUE(torch::allclose(mixed[0], none[0], 1e-6, 1e-6));  // disabled for sample 0 only
  EXPECT_TRUE(torch::allclose(mixed[1], pooled[1], 1e-6, 1e-6));
}

TEST(CavlaNet, WithoutProprioPoseReadsTheGripperWidthAndNothingElseOfTheRobotState) {
  cavla::ModelOptions o = tiny();
  o.proprio_pose = false;
  cavla::CavlaNet net = seeded_net(o, 2);
  torch::NoGradGuard no_grad;
  cavla::PolicyBatch b = random_batch(o, 2);
  const torch::Tensor before = net->forward(b);
  // Another pose and other joints: the same chunk.
  const torch::Tensor width = b.proprio.select(1, cavla::kProprioGripperIndex).clone();
  b.proprio = torch::randn({2, cavla::kProprioDims});
  b.proprio.select(1, cavla::kProprioGripperIndex) = width;
  EXPECT_TRUE(torch::allclose(net->forward(b), before, 1e-6, 1e-6));
  // Another gripper width: another chunk.
  b.proprio.select(1, cavla::kProprioGripperIndex) = width + 1.0;
  EXPECT_FALSE(torch::allclose(net->forward(b), before, 1e-4, 1e-4));
  // The option is part of the checkpoint's shape; checkpoints from before it read the pose.
  EXPECT_FALSE(cavla::ModelOptions::from_json(o.to_json()).proprio_pose);
  nlohmann::json old = o.to_json();
  old.erase("proprio_pose");
  EXPECT_TRUE(cavla::ModelOptions::from_json(old).proprio_pose);
}

TEST(Proprioception, TheVelocityIsTheBackwardDifferenceOverTheLastStepAndZeroAfterAGapOrWithTheClockGoneBack) {
  const Eigen::Vector3d before(0.5, 0.1, 0.3), now(0.501, 0.098, 0.2995);
  const Eigen::Vector3f v = cavla::tcp_velocity(before, now, 0.05, 0.05);
  EXPECT_TRUE(v.isApprox(Eigen::Vector3f(0.02f, -0.04f, -0.01f), 1e-4f)) << v.transpose();
  EXPECT_TRUE(cavla::tcp_velocity(before, now, 0.1, 0.05).isApprox(v / 2.0f, 1e-4f));  // a late step
  EXPECT_EQ(cavla::tcp_velocity(before, now, 0.2, 0.05), Eigen::Vector3f::Zero());     // a gap of 4 steps
  EXPECT_EQ(cavla::tcp_velocity(before, now, 0.0, 0.05), Eigen::Vector3f::Zero());
  EXPECT_EQ(cavla::tcp_velocity(before, now, -3.0, 0.05), Eigen::Vector3f::Zero());  // a new episode
  // The features: the pose, gripper and joints, then the velocity with the option.
  cavla::ModelOptions o = tiny();
  Eigen::Isometry3d X_BE = Eigen::Isometry3d::Identity();
  X_BE.translation() = now;
  const Eigen::VectorXd q = Eigen::VectorXd::LinSpaced(7, -1.0, 1.0);
  EXPECT_EQ(cavla::proprio_features(o, X_BE, 0.04, q, v).size(), cavla::kProprioDims);
  o.proprio_velocity = true;
  const Eigen::VectorXf p = cavla::proprio_features(o, X_BE, 0.04, q, v);
  ASSERT_EQ(p.size(), o.proprio_dims());
  EXPECT_EQ(p.head<cavla::kProprioDims>(), cavla::encode_proprio(X_BE, 0.04, q));
  EXPECT_EQ(Eigen::Vector3f(p.tail<3>()), v);
  EXPECT_THROW(cavla::proprio_features(o, X_BE, 0.04, q, Eigen::Vector3f(0.0f, NAN, 0.0f)), cavla::CoreError);
  // Mirrored: v_y negated beside the mirrored pose, and back again.
  const Eigen::VectorXf m = cavla::mirror_proprio(p);
  EXPECT_EQ(Eigen::Vector3f(m.tail<3>()), Eigen::Vector3f(v.x(), -v.y(), v.z()));
  EXPECT_EQ(m.head<cavla::kProprioDims>(),
            cavla::mirror_proprio(Eigen::Matrix<float, cavla::kProprioDims, 1>(p.head<cavla::kProprioDims>())));
  EXPECT_TRUE(cavla::mirror_proprio(m).isApprox(p, 1e-6f));
  EXPECT_THROW(cavla::mirror_proprio(Eigen::VectorXf(p.head(12))), cavla::CoreError);
}

TEST(CavlaNet, WithProprioVelocityReadsTheVelocityAndRefusesAProprioceptionWithoutIt) {
  cavla::ModelOptions o = tiny();
  o.proprio_velocity = true;
  cavla::CavlaNet net = seeded_net(o, 4);
  torch::NoGradGuard no_grad;
  cavla::PolicyBatch b = random_batch(o, 2);
  ASSERT_EQ(b.proprio.size(1), cavla::kProprioDims + cavla::kVelocityDims);
  const torch::Tensor before = net->forward(b);
  b.proprio.select(1, cavla::kProprioDims + 2) += 1.0;  // another v_z
  EXPECT_FALSE(torch::allclose(net->forward(b), before, 1e-4, 1e-4));
  b.proprio = b.proprio.slice(1, 0, cavla::kProprioDims);
  try {
    net->forward(b);
    FAIL() << "a model that reads the velocity ran without it";
  } catch (const cavla::CoreError& e) {
    EXPECT_NE(std::string(e.what()).find("has 17 numbers per sample, the model reads 20"), std::string::npos)
        << e.what();
  }
  // Part of the checkpoint's shape; checkpoints from before it read no velocity.
  EXPECT_TRUE(cavla::ModelOptions::from_json(o.to_json()).proprio_velocity);
  nlohmann::json old = o.to_json();
  old.erase("proprio_velocity");
  EXPECT_FALSE(cavla::ModelOptions::from_json(old).proprio_velocity);
}

TEST(CavlaNet, ReadsEachRoiEntitysPositionUnlessRoiIsOffForTheSample) {
  cavla::ModelOptions o = tiny();
  o.roi_entities = 2;
  cavla::CavlaNet net = seeded_net(o, 3);
  torch::NoGradGuard no_grad;
  cavla::PolicyBatch b = random_batch(o, 2);
  const Eigen::Vector3f p_BE(0.5f, 0.0f, 0.3f);
  auto entities = [&](float y) {  // sample 0: the object and an unseen area; sample 1: the object and the area
    torch::Tensor t = torch::zeros({2, 2, cavla::kEntityDims});
    const auto object = cavla::encode_entity(Eigen::Vector3f(0.6f, y, 0.05f), p_BE);
    const auto area = cavla::encode_entity(Eigen::Vector3f(0.7f, 0.2f, 0.0f), p_BE);
    for (int d = 0; d < cavla::kEntityDims; ++d) {
      t[0][0][d] = object(d);
      t[1][0][d] = object(d);
      t[1][1][d] = area(d);
    }
    return t;
  };
  b.entities = entities(0.1f);
  b.roi_enabled = torch::tensor({1, 1}, torch::kUInt8).to(torch::kBool);
  const torch::Tensor here = net->forward(b);
  // The object 20 cm to the side: another chunk, for both samples.
  b.entities = entities(-0.1f);
  const torch::Tensor there = net->forward(b);
  EXPECT_FALSE(torch::allclose(here[0], there[0], 1e-4, 1e-4));
  EXPECT_FALSE(torch::allclose(here[1], there[1], 1e-4, 1e-4));
  // Without ROI for sample 1, where the entities are does not matter to it.
  b.roi_enabled = torch::tensor({1, 0}, torch::kUInt8).to(torch::kBool);
  const torch::Tensor off_there = net->forward(b);
  b.entities = entities(0.1f);
  EXPECT_TRUE(torch::allclose(net->forward(b)[1], off_there[1], 1e-6, 1e-6));
  // A batch with the wrong number of entities is refused, naming both shapes.
  b.entities = torch::zeros({2, 3, cavla::kEntityDims});
  EXPECT_THROW(net->forward(b), cavla::CoreError);
  // Checkpoints from before the option read no entity.
  nlohmann::json old = o.to_json();
  EXPECT_EQ(cavla::ModelOptions::from_json(old).roi_entities, 2);
  old.erase("roi_entities");
  EXPECT_EQ(cavla::ModelOptions::from_json(old).roi_entities, 0);
  // ... and their entities' positions as the mean of the mask's points.
  EXPECT_EQ(cavla::ModelOptions::from_json(o.to_json()).entity_position, "top_centre");
  old.erase("entity_position");
  EXPECT_EQ(cavla::ModelOptions::from_json(old).entity_position, "mean");
  // ... and hold no hidden object at its last clear view; how entities are read is not the network.
  EXPECT_FALSE(cavla::ModelOptions::from_json(old).hold_hidden_entities);
  cavla::ModelOptions held = o;
  held.hold_hidden_entities = true;
  held.entity_position = "mean";
  EXPECT_TRUE(cavla::ModelOptions::from_json(held.to_json()).hold_hidden_entities);
  EXPECT_TRUE(held.same_network(o));
  EXPECT_FALSE(held == o);
  held.width *= 2;
  EXPECT_FALSE(held.same_network(o));
  old["entity_position"] = "median";
  try {
    cavla::ModelOptions::from_json(old);
    FAIL();
  } catch (const cavla::CoreError& e) {
    EXPECT_NE(std::string(e.what()).find("entity_position must be top_centre or mean, got 'median'"), std::string::npos)
        << e.what();
  }
}

TEST(Lora, TrainsOnlyTheAdaptersKeepsTheBaseBitIdenticalAndMergesWithin1e5) {
  torch::manual_seed(2);
  const cavla::ModelOptions o = tiny();
  cavla::CavlaNet net(o, 20);
  std::map<std::string, torch::Tensor> before;
  for (const auto& p : net->named_parameters()) before[p.key()] = p.value().clone();
  net->enable_lora(4, 8.0);
  net->freeze_for_lora();
  std::vector<torch::Tensor> trainable;
  for (const auto& p : net->parameters()) {
    if (p.requires_grad()) trainable.push_back(p);
  }
  torch::optim::AdamW opt(trainable, torch::optim::AdamWOptions(1e-2));
  const cavla::PolicyBatch b = random_batch(o, 4);
  const torch::Tensor target = torch::randn({4, o.chunk, 10});
  for (int i = 0; i < 20; ++i) {
    opt.zero_grad();
    cavla::action_l1(net->forward(b), target).mean().backward();
    opt.step();
  }
  int frozen = 0;
  for (const auto& p : net->named_parameters()) {
    const std::string& n = p.key();
    if (n.find("_block") != std::string::npos && n.find("lora_") == std::string::npos) {
      EXPECT_TRUE(torch::equal(p.value(), before.at(n))) << n;  // bit-identical
      ++frozen;
    }
  }
  EXPECT_GT(frozen, 10);
  net->eval();
  torch::NoGradGuard no_grad;
  const torch::Tensor unmerged = net->forward(b);
  std::int64_t adapter_numel = 0;
  for (const auto& [n, t] : net->adapter_parameters()) adapter_numel += t.numel();
  EXPECT_GT(adapter_numel, 0);
  EXPECT_LT(adapter_numel * 5, net->parameter_count());
  net->merge_lora();
  EXPECT_TRUE(net->adapter_parameters().empty());
  EXPECT_LE((net->forward(b) - unmerged).abs().max().item<float>(), 1e-5f);
}

TEST(IdleSteps, AreStillPosesWithTheFingersWhereTheUnchangedCommandSendsThem) {
  // 12 steps at one pose; the close is commanded at step 6, the fingers follow at 8.
  cavla::Episode e;
  const int T = 12;
  e.actions = cavla::RowMatrixXd::Zero(T, 7);
  e.waypoints = cavla::RowMatrixXd::Zero(T, 8);
  e.gripper_states = cavla::RowMatrixXd::Constant(T, 2, 0.04);
  for (int t = 0; t < T; ++t) {
    e.waypoints.row(t) << 0.5, 0.0, 0.3, 1.0, 0.0, 0.0, 0.0, t >= 6 ? 1.0 : 0.0;
    if (t >= 8) e.gripper_states.row(t).setConstant(0.02);
  }
  e.waypoints(11, 0) += 0.002;                 // the arm moves 2 mm at the last step
  EXPECT_TRUE(cavla::is_idle_step(e, 0, 4));   // open, told to stay open, nothing moves
  EXPECT_FALSE(cavla::is_idle_step(e, 3, 4));  // the close is commanded within the chunk
  EXPECT_FALSE(cavla::is_idle_step(e, 6, 2));  // commanded closed, the fingers still open
  EXPECT_FALSE(cavla::is_idle_step(e, 7, 2));
  EXPECT_TRUE(cavla::is_idle_step(e, 8, 2));   // closed as commanded, still
  EXPECT_FALSE(cavla::is_idle_step(e, 8, 4));  // the chunk reaches the 2 mm move
  EXPECT_THROW(cavla::is_idle_step(e, T, 2), cavla::CoreError);
}

TEST(RestStarts, AreStillStepsBeforeAMoveOfMoreThan2mmWithTheGripperCommandUnchanged) {
  // Still at x = 0.5 m up to step 4, then the expert's ramp along x; the close is commanded at 7.
  cavla::Episode e;
  const std::vector<double> x_mm = {0, 0, 0, 0, 0, 0.4, 3.0, 8.7, 17.0, 27.0, 40.0, 52.0};
  const int T = static_cast<int>(x_mm.size());
  e.actions = cavla::RowMatrixXd::Zero(T, 7);
  e.waypoints = cavla::RowMatrixXd::Zero(T, 8);
  e.gripper_states = cavla::RowMatrixXd::Constant(T, 2, 0.04);
  for (int t = 0; t < T; ++t) e.waypoints.row(t) << 0.5 + 1e-3 * x_mm[t], 0.0, 0.3, 1.0, 0.0, 0.0, 0.0, t >= 7;
  EXPECT_FALSE(cavla::is_rest_start(e, 0, 4));  // still to the chunk's end
  EXPECT_TRUE(cavla::is_rest_start(e, 2, 4));   // 3 mm away by step 6
  EXPECT_TRUE(cavla::is_rest_start(e, 4, 2));
  EXPECT_TRUE(cavla::is_rest_start(e, 5, 1));   // 0.4 mm since the step before: still slow
  EXPECT_FALSE(cavla::is_rest_start(e, 6, 1));  // 2.6 mm since the step before: moving
  EXPECT_FALSE(cavla::is_rest_start(e, 4, 4));  // the close is commanded within the chunk
  EXPECT_THROW(cavla::is_rest_start(e, T, 2), cavla::CoreError);
}

TEST(Trainer, LearnsOneEpisodeQuickly) {
  // The short version of the overfit test (cavla_core_slow_tests has the full one).
  cavla::PolicyConfig c = tiny_config(300);
  c.training.val_fraction = 0.0;  // one demo: validation is that demo
  c.training.lr = 3e-3;
  c.training.weight_decay = 0.0;
  c.model = cavla::testing::tiny_model(32);
  const std::string out = temp_dir("learns");
  cavla::Trainer trainer(c, out);
  cavla::Decomposer narrator;
  trainer.load_data({kEpisode}, narrator, {}, kDepthConfig, 8);
  const cavla::TrainSummary s = trainer.run();
  ASSERT_FALSE(s.metrics.empty());
  std::printf("300 steps: val L1 %.4f, position %.2f cm, gripper %.3f, %.1f s\n", *s.metrics.back().val_l1,
              *s.metrics.back().val_position_cm, *s.metrics.back().val_gripper_accuracy, s.wall_s);
  // From about 0.5 untrained. The figure depends on the CPU (BLAS kernels round differently and
  // 300 steps amplify it): 0.092 on an AVX2 EPYC, under 0.08 on the machines before it. A
  // quarter of the untrained loss still tells training that learns from training that does not.
  EXPECT_LT(*s.metrics.back().val_l1, 0.125);
  EXPECT_TRUE(fs::exists(out + "/metrics.csv"));
  EXPECT_TRUE(fs::exists(out + "/checkpoint/model.json"));
}

TEST(Trainer, IsDeterministicForASeedAndDisablesRoiForItsShareOfSamples) {
  auto train = [](const std::string& out) {
    cavla::PolicyConfig c = tiny_config(150);
    c.training.shift_px = 2;
    c.training.brightness = 0.1;
    c.training.proprio_noise = 0.1;  // every augmentation draws from the seeded generator
    c.training.entity_noise_m = 0.01;
    c.model.roi_entities = 2;
    cavla::Trainer trainer(c, out);
    cavla::Decomposer narrator;
    const cavla::RoiSource roi = [&](const std::string&, const cavla::Episode&, int step) {
      cavla::RoiSample r{Eigen::MatrixXf::Constant(4, 4, 0.5f), {Eigen::Vector3f(0.6f, 0.01f * step, 0.05f)}};
      return std::optional<cavla::RoiSample>(r);
    };
    trainer.load_data({kEpisode}, narrator, roi, kDepthConfig, 8);
    trainer.run();
    return trainer.roi_enabled_share();
  };
  const std::string a = temp_dir("seed_a"), b = temp_dir("seed_b");
  const double share = train(a);
  train(b);
  // 150 steps x 8 samples: 1200 draws; the binomial's standard deviation is 1.3%.
  EXPECT_NEAR(share, 0.7, 0.04);
  std::ifstream fa(a + "/checkpoint/weights.pt", std::ios::binary), fb(b + "/checkpoint/weights.pt", std::ios::binary);
  const std::string wa((std::istreambuf_iterator<char>(fa)), {}), wb((std::istreambuf_iterator<char>(fb)), {});
  ASSERT_GT(wa.size(), 1000u);
  EXPECT_TRUE(wa == wb) << "the same seed gave different weights";
}

TEST(Trainer, ResumedFromItsLastCheckpointEndsWithTheWeightsAndMetricsOfARunNeverCutOff) {
  auto config = [] {
    cavla::PolicyConfig c = tiny_config(20);
    c.training.validate_every = 5;
    c.training.checkpoint_every = 12;  // between validations: the running loss must be kept too
    c.training.shift_px = 2;
    c.training.brightness = 0.1;
    return c;
  };
  cavla::Decomposer narrator;
  auto trainer = [&](const std::string& out) {
    auto t = std::make_unique<cavla::Trainer>(config(), out);
    t->load_data({kEpisode}, narrator, {}, kDepthConfig, 32);
    return t;
  };
  const std::string whole = temp_dir("resume_whole"), cut = temp_dir("resume_cut");
  const cavla::TrainSummary expected = trainer(whole)->run();
  struct Killed {};
  // Killed at step 15: steps 13 to 15 are lost with the process, as they would be.
  EXPECT_THROW(trainer(cut)->run([](const cavla::TrainMetrics& m, int) {
    if (m.step == 15) throw Killed{};
  }),
               Killed);
  const auto resumed = trainer(cut);
  ASSERT_TRUE(resumed->resume());
  const cavla::TrainSummary s = resumed->run();
  auto bytes = [](const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(f)), {});
  };
  const std::string w = bytes(whole + "/checkpoint/weights.pt");
  ASSERT_GT(w.size(), 1000u);
  EXPECT_TRUE(w == bytes(cut + "/checkpoint/weights.pt")) << "the resumed run ended with other weights";
  ASSERT_EQ(s.metrics.size(), expected.metrics.size());
  for (std::size_t i = 0; i < s.metrics.size(); ++i) {
    EXPECT_EQ(s.metrics[i].step, expected.metrics[i].step) << "row " << i;
    EXPECT_EQ(s.metrics[i].lr, expected.metrics[i].lr) << "row " << i;
    EXPECT_EQ(s.metrics[i].train_l1, expected.metrics[i].train_l1) << "row " << i;
    EXPECT_EQ(s.metrics[i].val_l1, expected.metrics[i].val_l1) << "row " << i;
    EXPECT_EQ(s.metrics[i].val_position_cm, expected.metrics[i].val_position_cm) << "row " << i;
  }
  // metrics.csv has every row, the ones from before the cut too.
  std::ifstream csv(cut + "/metrics.csv");
  std::string line;
  int rows = -1;  // the header
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, 4);
  EXPECT_GE(s.wall_s, s.metrics[1].elapsed_s);  // the wall time counts the run before the cut
}

namespace {
/// `config` trained on the bundled episode (every 16th step) into `out`; from `parent` with LoRA
/// rank `lora_rank` when given.
void train_tiny(const cavla::PolicyConfig& config, const std::string& out, const std::string& parent = "",
                int lora_rank = 0) {
  cavla::Decomposer narrator;
  cavla::Trainer trainer(config, out);
  if (!parent.empty()) trainer.finetune_from(parent, lora_rank);
  trainer.load_data({kEpisode}, narrator, {}, kDepthConfig, 16);
  trainer.run();
}

/// A network of `config`'s shape refuses to fine-tune `parent`, naming both architectures.
void expect_finetuning_refused(const cavla::PolicyConfig& config, const std::string& parent) {
  cavla::Trainer other(config, temp_dir("refused"));
  try {
    other.finetune_from(parent, 0);
    ADD_FAILURE() << "a network of another shape loaded " << parent;
  } catch (const cavla::CoreError& e) {
    EXPECT_NE(std::string(e.what()).find("holds a model of architecture"), std::string::npos) << e.what();
  }
}
}  // namespace

TEST(Trainer, FineTunesIntoACheckpointThatReadsItsEntitiesAnotherWayButRefusesAnotherNetwork) {
  const std::string base = temp_dir("reading_base"), tuned = temp_dir("reading_tuned");
  train_tiny(tiny_config(10), base);
  cavla::PolicyConfig held = tiny_config(5);
  held.model.hold_hidden_entities = true;
  train_tiny(held, tuned, base + "/checkpoint");
  EXPECT_TRUE(cavla::CavlaPolicy::load(tuned + "/checkpoint").info().model.hold_hidden_entities);
  cavla::PolicyConfig wider = tiny_config(5);
  wider.model.width *= 2;
  expect_finetuning_refused(wider, base + "/checkpoint");
}

TEST(Trainer, FineTunesWithLoraIntoASmallAdapterFileAndLeavesTheBaseUntouched) {
  const std::string base = temp_dir("lora_base"), tuned = temp_dir("lora_tuned");
  train_tiny(tiny_config(10), base);
  train_tiny(tiny_config(20), tuned, base + "/checkpoint", 2);
  const std::string adapters = tuned + "/checkpoint/adapters.pt", weights = tuned + "/checkpoint/weights.pt";
  ASSERT_TRUE(fs::exists(adapters));
  EXPECT_LT(fs::file_size(adapters) * 10, fs::file_size(weights));  // the adapters are stored apart, and small
  // The frozen transformer weights are bit-identical to the base checkpoint's.
  torch::serialize::InputArchive a, b;
  a.load_from(base + "/checkpoint/weights.pt");
  b.load_from(weights);
  for (const std::string name : {"fusion_block0.qkv.base.weight", "text_block0.ff1.base.weight"}) {
    torch::Tensor x, y;
    ASSERT_TRUE(a.try_read(name, x)) << name;
    ASSERT_TRUE(b.try_read(name, y)) << name;
    EXPECT_TRUE(torch::equal(x, y)) << name;
  }
  // Loaded merged or not, the policy is the same within 1e-5 (checked on the network in the Lora test).
  EXPECT_EQ(cavla::CavlaPolicy::load(tuned + "/checkpoint", false).info().model, tiny());
}

TEST(Policy, LoadsACheckpointThatReproducesItsOutputsAndRefusesBadInput) {
  const std::string out = temp_dir("policy");
  cavla::PolicyConfig c = tiny_config(30);
  cavla::Trainer trainer(c, out);
  cavla::Decomposer narrator;
  trainer.load_data({kEpisode}, narrator, {}, kDepthConfig, 16);
  trainer.run();
  cavla::CavlaPolicy policy = cavla::CavlaPolicy::load(out + "/checkpoint");
  EXPECT_EQ(policy.info().model, tiny());
  // An observation from the recording itself.
  cavla::EpisodeReader reader(kEpisode);
  const cavla::Episode e = reader.read(0);
  const cavla::PolicyInput in = cavla::recorded_input(reader.info(), e, tiny().cameras, 10);
  cavla::TaskContext task{reader.info().instruction, narrator.narrate(reader.info().instruction), std::nullopt, {}};
  const cavla::ActionChunk chunk = policy.act(in, task);
  ASSERT_EQ(chunk.waypoints.size(), 4u);
  EXPECT_NO_THROW(chunk.validate());
  // A second load gives exactly the same chunk.
  cavla::CavlaPolicy again = cavla::CavlaPolicy::load(out + "/checkpoint");
  const cavla::ActionChunk same = again.act(in, task);
  for (std::size_t k = 0; k < 4; ++k) {
    EXPECT_TRUE(same.waypoints[k].X_BE.isApprox(chunk.waypoints[k].X_BE, 0.0)) << k;
  }
  // Bad input: a missing camera, NaN in the proprioception, an ROI grid of another size.
  cavla::PolicyInput no_wrist = in;
  no_wrist.frames.erase("eye_in_hand");
  try {
    policy.act(no_wrist, task);
    FAIL();
  } catch (const cavla::CoreError& err) {
    EXPECT_NE(std::string(err.what()).find("'eye_in_hand'"), std::string::npos) << err.what();
  }
  cavla::PolicyInput nan = in;
  nan.robot.q(3) = std::nan("");
  try {
    policy.act(nan, task);
    FAIL();
  } catch (const cavla::CoreError& err) {
    EXPECT_NE(std::string(err.what()).find("element 13"), std::string::npos) << err.what();
  }
  cavla::TaskContext wrong = task;
  wrong.roi_weights = Eigen::MatrixXf::Ones(8, 8);
  EXPECT_THROW(policy.act(in, wrong), cavla::CoreError);
  // A checkpoint of another version or architecture names both.
  auto j = nlohmann::json::parse(std::ifstream(out + "/checkpoint/model.json"));
  j["version"] = 99;
  std::ofstream(out + "/checkpoint/model.json") << j.dump();
  try {
    cavla::CavlaPolicy::load(out + "/checkpoint");
    FAIL();
  } catch (const cavla::CoreError& err) {
    EXPECT_NE(std::string(err.what()).find("version 99"), std::string::npos) << err.what();
    EXPECT_NE(std::string(err.what()).find("version 1"), std::string::npos) << err.what();
  }
  j["version"] = 1;
  j["model"]["width"] = 64;
  std::ofstream(out + "/checkpoint/model.json") << j.dump();
  try {
    cavla::CavlaPolicy::load(out + "/checkpoint");
    FAIL();
  } catch (const cavla::CoreError& err) {
    EXPECT_NE(std::string(err.what()).find("weights.pt"), std::string::npos) << err.what();
  }
}

namespace {

/// Bytes the process holds from malloc (every arena, and mmapped blocks).
std::size_t heap_in_use() {
  const struct mallinfo2 m = ::mallinfo2();
  return m.uordblks + m.hblkhd;
}

/// A policy of the tiny shape with untrained weights, the recorded step 10 and its task.
struct TinyPolicyAtAStep {
  cavla::CavlaPolicy policy = cavla::CavlaPolicy::untrained(tiny(), kDepthConfig, {"pick up the soda can"}, 3);
  cavla::EpisodeReader reader{kEpisode};
  cavla::Episode e = reader.read(0);
  cavla::PolicyInput in = cavla::recorded_input(reader.info(), e, tiny().cameras, 10);
  cavla::TaskContext task{
      reader.info().instruction, cavla::Decomposer().narrate(reader.info().instruction), std::nullopt, {}};
};

void expect_same_chunk(const cavla::ActionChunk& a, const cavla::ActionChunk& b, double tolerance) {
  ASSERT_EQ(a.waypoints.size(), b.waypoints.size());
  for (std::size_t k = 0; k < a.waypoints.size(); ++k) {
    EXPECT_LE((a.waypoints[k].X_BE.translation() - b.waypoints[k].X_BE.translation()).norm(), tolerance) << k;
    EXPECT_LE((a.waypoints[k].X_BE.linear() - b.waypoints[k].X_BE.linear()).norm(), tolerance) << k;
    EXPECT_EQ(a.waypoints[k].gripper, b.waypoints[k].gripper) << k;
  }
}

}  // namespace

TEST(Trainer, FineTunesACheckpointIntoOneThatAlsoReadsTheVelocityAndActsAsItDidUntilTrained) {
  const std::string base = temp_dir("velocity_base"), tuned = temp_dir("velocity_tuned");
  train_tiny(tiny_config(10), base);
  cavla::PolicyConfig with_velocity = tiny_config(1);
  with_velocity.model.proprio_velocity = true;
  with_velocity.training.lr = 1e-12;  // one step that changes nothing measurable
  with_velocity.training.weight_decay = 0.0;
  train_tiny(with_velocity, tuned, base + "/checkpoint");
  cavla::CavlaPolicy parent = cavla::CavlaPolicy::load(base + "/checkpoint");
  cavla::CavlaPolicy widened = cavla::CavlaPolicy::load(tuned + "/checkpoint");
  EXPECT_TRUE(widened.info().model.proprio_velocity);
  // The normalizer keeps the parent's 17 ranges and adds the velocity's, from the demos.
  const auto j = nlohmann::json::parse(std::ifstream(tuned + "/checkpoint/model.json"));
  const auto p = nlohmann::json::parse(std::ifstream(base + "/checkpoint/model.json"));
  ASSERT_EQ(j["proprio_normalizer"]["q01"].size(), 20u);
  for (std::size_t i = 0; i < 17; ++i) {
    EXPECT_EQ(j["proprio_normalizer"]["q99"][i], p["proprio_normalizer"]["q99"][i]) << i;
  }
  EXPECT_LT(j["proprio_normalizer"]["q01"][18].get<double>(), j["proprio_normalizer"]["q99"][18].get<double>());
  // Two consecutive steps of the recording: the second moves, and its chunk is the parent's
  // (the velocity's weights start at zero).
  cavla::EpisodeReader reader(kEpisode);
  const cavla::Episode e = reader.read(0);
  cavla::Decomposer narrator;
  cavla::TaskContext task{reader.info().instruction, narrator.narrate(reader.info().instruction), std::nullopt, {}};
  int t = 1;
  while ((cavla::recorded_pose(e, t).translation() - cavla::recorded_pose(e, t - 1).translation()).norm() < 1e-3) ++t;
  cavla::PolicyInput a = cavla::recorded_input(reader.info(), e, tiny().cameras, t - 1);
  cavla::PolicyInput b = cavla::recorded_input(reader.info(), e, tiny().cameras, t);
  a.robot.stamp_s = 1.0;
  b.robot.stamp_s = 1.05;
  widened.act(a, task);
  expect_same_chunk(widened.act(b, task), parent.act(b, task), 1e-5);
  // The velocity is not taken away.
  expect_finetuning_refused(tiny_config(1), tuned + "/checkpoint");
}

TEST(Trainer, FineTunesAOneChunkHeadIntoSeveralProposalsThatStartAsItsCopies) {
  const std::string base = temp_dir("proposals_base"), tuned = temp_dir("proposals_tuned");
  train_tiny(tiny_config(10), base);
  cavla::PolicyConfig several = tiny_config(1);
  several.model.action_hypotheses = 3;
  several.training.lr = 1e-12;  // one step that changes nothing measurable
  several.training.weight_decay = 0.0;
  train_tiny(several, tuned, base + "/checkpoint");
  EXPECT_EQ(cavla::CavlaPolicy::load(tuned + "/checkpoint").info().model.action_hypotheses, 3);
  torch::serialize::InputArchive a, b;
  a.load_from(base + "/checkpoint/weights.pt");
  b.load_from(tuned + "/checkpoint/weights.pt");
  torch::Tensor w1, w3, s;
  ASSERT_TRUE(a.try_read("head.2.weight", w1));
  ASSERT_TRUE(b.try_read("head.2.weight", w3));
  ASSERT_TRUE(b.try_read("head_score.2.weight", s));
  ASSERT_EQ(w3.size(0), 3 * cavla::kActionDims);
  const double spread = w1.std().item<double>();
  for (std::int64_t k = 0; k < 3; ++k) {
    const torch::Tensor copy = w3.narrow(0, k * cavla::kActionDims, cavla::kActionDims);
    const double off = (copy - w1).abs().max().item<double>();
    EXPECT_LT(off, 0.15 * spread) << k;  // 2% noise: well under a tenth of the layer's spread
    EXPECT_GT(off, 0.0) << k;            // but apart, so that training can pull them apart
  }
  // Whichever proposal it takes, it acts about as its parent did.
  cavla::EpisodeReader reader(kEpisode);
  const cavla::Episode e = reader.read(0);
  const cavla::TaskContext task{
      reader.info().instruction, cavla::Decomposer().narrate(reader.info().instruction), std::nullopt, {}};
  const cavla::PolicyInput in = cavla::recorded_input(reader.info(), e, tiny().cameras, 20);
  cavla::CavlaPolicy parent = cavla::CavlaPolicy::load(base + "/checkpoint");
  cavla::CavlaPolicy grown = cavla::CavlaPolicy::load(tuned + "/checkpoint");
  expect_same_chunk(grown.act(in, task), parent.act(in, task), 0.01);
  // Several proposals do not become one again, nor another number.
  expect_finetuning_refused(tiny_config(1), tuned + "/checkpoint");
  cavla::PolicyConfig two = tiny_config(1);
  two.model.action_hypotheses = 2;
  expect_finetuning_refused(two, tuned + "/checkpoint");
}

TEST(Policy, ReadsTheVelocityFromItsLastActAndNoneAtTheFirstOrWhenTheClockWentBack) {
  cavla::ModelOptions o = tiny();
  o.proprio_velocity = true;
  auto make = [&] { return cavla::CavlaPolicy::untrained(o, kDepthConfig, {"pick up the soda can"}, 3); };
  cavla::EpisodeReader reader(kEpisode);
  const cavla::Episode e = reader.read(0);
  const cavla::TaskContext task{
      reader.info().instruction, cavla::Decomposer().narrate(reader.info().instruction), std::nullopt, {}};
  cavla::PolicyInput before = cavla::recorded_input(reader.info(), e, o.cameras, 10);
  cavla::PolicyInput now = before;
  now.robot.X_BE.translation() += Eigen::Vector3d(0.0, 0.0, -0.002);  // 4 cm/s down over the step
  before.robot.stamp_s = 2.0;
  now.robot.stamp_s = 2.05;
  cavla::CavlaPolicy fresh = make(), moving = make(), new_episode = make();
  const cavla::ActionChunk at_rest = fresh.act(now, task);
  moving.act(before, task);
  const cavla::ActionChunk in_motion = moving.act(now, task);
  EXPECT_GT((in_motion.waypoints[0].X_BE.translation() - at_rest.waypoints[0].X_BE.translation()).norm(), 1e-6);
  cavla::PolicyInput last_episode = before;
  last_episode.robot.stamp_s = 40.0;
  new_episode.act(last_episode, task);
  expect_same_chunk(new_episode.act(now, task), at_rest, 1e-6);
}

TEST(Policy, ExportsToTorchScriptThatLoadsInCppAndActsAsTheCheckpointDoes) {
  TinyPolicyAtAStep s;
  const std::string file = temp_dir("export") + ".pt";
  s.policy.export_torchscript(file);
  // Through the policy API, with and without ROI.
  cavla::CavlaPolicy scripted = cavla::CavlaPolicy::load(file);
  EXPECT_TRUE(scripted.is_torchscript());
  EXPECT_FALSE(s.policy.is_torchscript());
  EXPECT_EQ(scripted.info().model, tiny());
  EXPECT_EQ(scripted.info().parameters, s.policy.info().parameters);
  expect_same_chunk(scripted.act(s.in, s.task), s.policy.act(s.in, s.task), 1e-5);
  cavla::TaskContext with_roi = s.task;
  with_roi.roi_weights = Eigen::MatrixXf::Zero(tiny().static_grid, tiny().static_grid);
  (*with_roi.roi_weights)(1, 2) = 1.0f;
  const cavla::ActionChunk roi_chunk = s.policy.act(s.in, with_roi);
  expect_same_chunk(scripted.act(s.in, with_roi), roi_chunk, 1e-5);
  // The ROI reaches the traced graph: the same step without it acts differently.
  EXPECT_GT(
      (roi_chunk.waypoints[0].X_BE.translation() - scripted.act(s.in, s.task).waypoints[0].X_BE.translation()).norm(),
      1e-7);
  // Plain libtorch reads it, with the documented arguments.
  torch::jit::Module raw = torch::jit::load(file);
  std::vector<std::string> names;
  for (const auto& arg : raw.get_method("forward").function().getSchema().arguments()) names.push_back(arg.name());
  EXPECT_EQ(names, (std::vector<std::string>{"self", "image_agentview", "image_eye_in_hand", "points_agentview",
                                             "points_eye_in_hand", "has_depth", "proprio", "text", "roi_weights",
                                             "roi_enabled"}));
  torch::Tensor text = torch::full({1, 40}, cavla::Tokenizer::kPad, torch::kInt64);
  text.index_put_({0, 0}, cavla::Tokenizer::kCls);  // as the tokenizer starts every text
  const torch::Tensor out =
      raw.forward({torch::rand({1, 3, 64, 64}), torch::rand({1, 3, 64, 64}), torch::rand({1, 32, 3}),
                   torch::rand({1, 32, 3}), torch::ones({1, 2}, torch::kBool), torch::zeros({1, 17}), text,
                   torch::ones({1, 4, 4}), torch::zeros({1}, torch::kBool)})
          .toTensor();
  EXPECT_EQ(out.sizes(), (std::vector<std::int64_t>{1, 4, cavla::kActionDims}));
  EXPECT_TRUE(torch::isfinite(out).all().item<bool>());
  // An export is not exported again; a file that is not TorchScript is named.
  EXPECT_THROW(scripted.export_torchscript(file + ".again"), cavla::CoreError);
  const std::string junk = temp_dir("junk") + ".pt";
  std::ofstream(junk) << "not a zip archive";
  try {
    cavla::CavlaPolicy::load(junk);
    FAIL();
  } catch (const cavla::CoreError& err) {
    EXPECT_NE(std::string(err.what()).find("neither a checkpoint directory nor a TorchScript file"), std::string::npos)
        << err.what();
  }
}

TEST(Policy, ActsFromAnotherThreadAlikeWithoutGrowingItsHeap) {
  TinyPolicyAtAStep s;
  const cavla::ActionChunk here = s.policy.act(s.in, s.task);
  std::size_t after_warmup = 0, after_calls = 0;
  cavla::ActionChunk there;
  std::thread caller([&] {
    for (int i = 0; i < 10; ++i) s.policy.act(s.in, s.task);  // the thread's own arena and caches
    after_warmup = heap_in_use();
    for (int i = 0; i < 100; ++i) there = s.policy.act(s.in, s.task);
    after_calls = heap_in_use();
  });
  caller.join();
  expect_same_chunk(there, here, 0.0);
  // A leak of one small tensor per call would be 100 of them.
  EXPECT_LT(static_cast<double>(after_calls) - static_cast<double>(after_warmup), 64.0 * 1024.0)
      << "heap " << after_warmup << " -> " << after_calls << " bytes over 100 calls";
}

TEST(VisionEncoder, TrainsSavesAndReloadsATorchScriptEncoderInPlaceOfTheBuiltInCnn) {
  // A user's encoder, written in TorchScript: one strided convolution (64 px -> 8 x 8 x 12).
  torch::jit::Module user("__torch__.UserEncoder");
  const torch::Tensor initial = torch::randn({12, 3, 8, 8}) * 0.05;
  user.register_parameter("weight", initial.clone(), false);
  user.define("def forward(self, x):\n    return torch.relu(torch.conv2d(x, self.weight, None, [8, 8]))\n");
  const std::string file = temp_dir("user_encoder") + ".pt";
  user.save(file);
  const std::string out = temp_dir("scripted_encoder");
  cavla::PolicyConfig c = tiny_config(10);
  c.model.vision_encoder = file;
  cavla::Trainer trainer(c, out);
  cavla::Decomposer narrator;
  trainer.load_data({kEpisode}, narrator, {}, kDepthConfig, 16);
  trainer.run();
  // The checkpoint keeps its own copy of the module, and its trained weights.
  const fs::path dir = fs::path(out) / "checkpoint";
  EXPECT_TRUE(fs::is_regular_file(dir / cavla::kVisionEncoderFile));
  EXPECT_EQ(nlohmann::json::parse(std::ifstream(dir / "model.json"))["model"]["vision_encoder"], "vision_encoder.pt");
  torch::serialize::InputArchive weights;
  weights.load_from((dir / "weights.pt").string());
  torch::Tensor trained;
  ASSERT_TRUE(weights.try_read("vision_agentview.scripted_weight", trained));
  EXPECT_GT((trained - initial).abs().max().item<double>(), 0.0) << "the encoder's weights did not train";
  fs::remove(file);  // the checkpoint no longer needs the user's file
  cavla::CavlaPolicy policy = cavla::CavlaPolicy::load(dir.string());
  cavla::CavlaPolicy again = cavla::CavlaPolicy::load(dir.string());
  cavla::EpisodeReader reader(kEpisode);
  const cavla::Episode e = reader.read(0);
  const cavla::PolicyInput in = cavla::recorded_input(reader.info(), e, tiny().cameras, 10);
  const cavla::TaskContext task{
      reader.info().instruction, narrator.narrate(reader.info().instruction), std::nullopt, {}};
  const cavla::ActionChunk chunk = policy.act(in, task);
  expect_same_chunk(again.act(in, task), chunk, 0.0);
  // It traces into the TorchScript export too.
  policy.export_torchscript(out + "/policy.pt");
  expect_same_chunk(cavla::CavlaPolicy::load(out + "/policy.pt").act(in, task), chunk, 1e-5);
  // A file that is not TorchScript is named.
  cavla::ModelOptions bad = tiny();
  bad.vision_encoder = kEpisode;
  try {
    cavla::CavlaNet net(bad, 10);
    FAIL();
  } catch (const cavla::CoreError& err) {
    EXPECT_NE(std::string(err.what()).find("is not a TorchScript file"), std::string::npos) << err.what();
  }
}

TEST(Trainer, TrainsAFileWithoutDepthWithTheDepthBranchOffAndAWarning) {
  // Genuine LIBERO files have RGB only: a copy of the bundled episode without depth.
  const std::string file = temp_dir("no_depth") + ".hdf5";
  {
    cavla::EpisodeReader reader(kEpisode);
    cavla::Episode e = reader.read(0);
    e.depth.clear();
    cavla::EpisodeWriter writer(file, reader.info());
    writer.write(e);
  }
  const std::string out = temp_dir("no_depth_run");
  cavla::Trainer trainer(tiny_config(5), out);
  cavla::Decomposer narrator;
  trainer.load_data({file}, narrator, {}, kDepthConfig, 16);
  const cavla::TrainSummary s = trainer.run();
  ASSERT_FALSE(s.warnings.empty());
  EXPECT_NE(s.warnings.front().find("no depth in the recording: the depth branch is off"), std::string::npos)
      << s.warnings.front();
  const cavla::CavlaPolicy policy = cavla::CavlaPolicy::load(out + "/checkpoint");
  EXPECT_FALSE(policy.info().model.use_depth);
  EXPECT_LT(policy.info().parameters, cavla::CavlaPolicy::untrained(tiny(), kDepthConfig).info().parameters);
}
