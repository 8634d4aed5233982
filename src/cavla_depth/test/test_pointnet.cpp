#include <gtest/gtest.h>

#include <cavla_depth/depth_encoder.hpp>
#include <cavla_depth/pointnet.hpp>
#include <cstdio>
#include <filesystem>

namespace {

torch::Tensor random_cloud(int64_t B, int64_t N, uint64_t seed) {
  torch::manual_seed(seed);
  return torch::rand({B, N, 3}) * 0.4 - 0.2;
}

}  // namespace

TEST(PointNetEncoder, HasAboutAMillionParametersWithoutTheProjection) {
  cavla::PointNetEncoder encoder(cavla::PointNetOptions{});
  const int64_t without = encoder->parameter_count(false), with = encoder->parameter_count(true);
  std::printf("parameters: %lld without the projection, %lld with it\n", static_cast<long long>(without),
              static_cast<long long>(with));
  EXPECT_GE(without, 900000);
  EXPECT_LE(without, 1100000);
  EXPECT_EQ(with - without, 1024 * 256 + 256 + 256);  // projection weights, bias, no-depth token
}

TEST(PointNetEncoder, TheSpatialTransformStartsAsTheIdentity) {
  cavla::PointNetEncoder encoder(cavla::PointNetOptions{});
  const auto out = encoder->forward(random_cloud(2, 64, 1));
  EXPECT_TRUE(torch::allclose(out.input_transform, torch::eye(3).expand({2, 3, 3})));
}

TEST(PointNetEncoder, IsInvariantToTheOrderOfThePoints) {
  cavla::PointNetEncoder encoder(cavla::PointNetOptions{});
  encoder->eval();
  const torch::Tensor points = random_cloud(1, 512, 2);
  const torch::Tensor shuffled = points.index_select(1, torch::randperm(512));
  torch::NoGradGuard no_grad;
  const auto a = encoder->forward(points).embedding, b = encoder->forward(shuffled).embedding;
  EXPECT_LE((a - b).abs().max().item<float>(), 1e-5f);
}

TEST(PointNetEncoder, UsesTheNoDepthTokenWhereACameraHadNoValidDepth) {
  cavla::PointNetEncoder encoder(cavla::PointNetOptions{});
  torch::NoGradGuard no_grad;
  const torch::Tensor e = encoder->encode(random_cloud(2, 32, 3), torch::tensor({true, false}));
  EXPECT_TRUE(torch::equal(e[1], torch::zeros({256})));  // the token starts at zero and is learned
  EXPECT_FALSE(torch::equal(e[0], torch::zeros({256})));
}

TEST(PointNetEncoder, FeatureTransformIsOptionalAndRegularizedTowardOrthogonal) {
  cavla::PointNetOptions o;
  o.feature_transform = true;
  cavla::PointNetEncoder encoder(o);
  const auto out = encoder->forward(random_cloud(2, 64, 4));
  ASSERT_TRUE(out.feature_matrix.has_value());
  EXPECT_EQ(out.feature_matrix->sizes(), (std::vector<int64_t>{2, 64, 64}));
  EXPECT_NEAR(cavla::orthogonality_loss(*out.feature_matrix).item<float>(), 0.0f, 1e-6f);  // identity at start
}

TEST(PointNetEncoder, LearnsToRegressACloudsCentroid) {
  torch::manual_seed(0);
  torch::set_num_threads(2);  // libtorch starts with one thread here
  cavla::PointNetOptions o;
  o.width = 3;
  cavla::PointNetEncoder encoder(o);
  torch::optim::Adam optimizer(encoder->parameters(), torch::optim::AdamOptions(1e-3));
  double first = 0.0, last = 0.0;
  for (int step = 0; step < 200; ++step) {
    const torch::Tensor offsets = torch::rand({8, 1, 3}) - 0.5;
    const torch::Tensor points = torch::rand({8, 32, 3}) * 0.2 - 0.1 + offsets;
    const torch::Tensor loss = torch::mse_loss(encoder->forward(points).embedding, points.mean(1));
    optimizer.zero_grad();
    loss.backward();
    optimizer.step();
    if (step < 10) first += loss.item<double>() / 10;
    if (step >= 190) last += loss.item<double>() / 10;
  }
  EXPECT_LT(last, first / 10.0) << "first " << first << ", last " << last;
}

TEST(PointNetEncoder, SavesAndLoadsWithItsCheckpoint) {
  cavla::PointNetEncoder a(cavla::PointNetOptions{}), b(cavla::PointNetOptions{});
  const std::string path = (std::filesystem::path(::testing::TempDir()) / "pointnet.pt").string();
  torch::save(a, path);
  torch::load(b, path);
  a->eval();
  b->eval();
  torch::NoGradGuard no_grad;
  const torch::Tensor x = random_cloud(1, 128, 5);
  EXPECT_TRUE(torch::equal(a->forward(x).embedding, b->forward(x).embedding));
}

TEST(PointNetEncoder, RefusesPointsOfTheWrongShape) {
  cavla::PointNetEncoder encoder(cavla::PointNetOptions{});
  EXPECT_THROW(encoder->forward(torch::zeros({2, 3, 64})), c10::Error);
}

namespace {

cavla::SampledCloud sampled(int n, unsigned seed, bool has_depth = true) {
  std::srand(seed);
  cavla::SampledCloud s;
  s.xyz = Eigen::Matrix3Xf::Random(3, n) * 0.2f;
  s.distinct_points = n;
  s.has_depth = has_depth;
  return s;
}

}  // namespace

TEST(DepthEncoder, GivesOneTokenPerCameraFromItsOwnEncoder) {
  cavla::DepthEncoder encoder({"agentview", "eye_in_hand"});
  const cavla::SampledCloud s = sampled(256, 1);
  const Eigen::MatrixXf tokens = encoder.encode({s, s});
  ASSERT_EQ(tokens.rows(), 256);
  ASSERT_EQ(tokens.cols(), 2);
  EXPECT_TRUE(tokens.allFinite());
  // The same points give different tokens: the cameras do not share weights.
  EXPECT_GT((tokens.col(0) - tokens.col(1)).cwiseAbs().maxCoeff(), 1e-4f);
}

TEST(DepthEncoder, UsesTheNoDepthTokenForACameraWithoutDepth) {
  cavla::DepthEncoder encoder({"agentview", "eye_in_hand"});
  const Eigen::MatrixXf tokens = encoder.encode({sampled(64, 2), sampled(64, 3, false)});
  EXPECT_TRUE(tokens.col(1).isZero(0.0f));  // the learned token starts at zero
  EXPECT_FALSE(tokens.col(0).isZero(0.0f));
}

TEST(DepthEncoder, EncodesAnyNumberOfPointsAsTheSampledPathDoes) {
  cavla::DepthEncoder encoder({"agentview"});
  const cavla::SampledCloud s = sampled(300, 4);
  const Eigen::MatrixXf a = encoder.encode({s});
  const Eigen::VectorXf b = encoder.encode_points(0, s.xyz);
  EXPECT_LE((a.col(0) - b).cwiseAbs().maxCoeff(), 1e-6f);
  EXPECT_THROW(encoder.encode_points(1, s.xyz), cavla::DepthError);
}

TEST(DepthEncoder, SavesAndLoadsEveryCamerasWeights) {
  const std::string path = (std::filesystem::path(::testing::TempDir()) / "depth_encoder.pt").string();
  cavla::DepthEncoder a({"agentview", "eye_in_hand"}, {}, 1), b({"agentview", "eye_in_hand"}, {}, 2);
  const std::vector<cavla::SampledCloud> clouds = {sampled(128, 5), sampled(128, 6)};
  ASSERT_FALSE(a.encode(clouds).isApprox(b.encode(clouds)));
  a.save(path);
  b.load(path);
  EXPECT_TRUE(a.encode(clouds).isApprox(b.encode(clouds), 1e-7f));

  cavla::DepthEncoder other({"agentview", "front"});
  try {
    other.load(path);
    FAIL() << "loaded encoders of another camera";
  } catch (const cavla::DepthError& e) {
    EXPECT_NE(std::string(e.what()).find("'front'"), std::string::npos) << e.what();
  }
  EXPECT_THROW(other.load(path + ".missing"), cavla::DepthError);
}

TEST(DepthEncoder, RefusesMismatchedCloudsCamerasAndColour) {
  EXPECT_THROW(cavla::DepthEncoder({}), cavla::DepthError);
  EXPECT_THROW(cavla::DepthEncoder({"a", "a"}), cavla::DepthError);
  cavla::DepthEncoder encoder({"agentview", "eye_in_hand"});
  EXPECT_THROW(encoder.encode({sampled(16, 7)}), cavla::DepthError);
  cavla::PointNetOptions colour;
  colour.in_channels = 6;
  cavla::DepthEncoder rgb({"agentview"}, colour);
  EXPECT_THROW(rgb.encode({sampled(16, 8)}), cavla::DepthError);  // no colour carried
  cavla::SampledCloud s = sampled(16, 9);
  s.rgb = Eigen::Matrix<std::uint8_t, 3, Eigen::Dynamic>::Constant(3, 16, 128);
  EXPECT_TRUE(rgb.encode({s}).allFinite());
}
