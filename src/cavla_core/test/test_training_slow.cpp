// Slow (label "slow", run by ./scripts/test.sh --slow): training to convergence.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cavla_core/training.hpp>
#include <filesystem>

#include "tiny_model.hpp"

namespace fs = std::filesystem;

TEST(Trainer, OverfitsOneEpisodeToAValidationL1BelowOneHundredth) {
  cavla::PolicyConfig c;
  c.model = cavla::testing::tiny_model(32);
  c.training.steps = 3000;  // the bound
  c.training.batch = 8;
  c.training.lr = 3e-3;
  c.training.weight_decay = 0.0;
  c.training.warmup_steps = 20;
  c.training.validate_every = 500;
  c.training.checkpoint_every = 3000;
  c.training.val_fraction = 0.0;  // one demo: validation is that demo
  c.training.shift_px = 0;
  c.training.brightness = c.training.contrast = c.training.saturation = 0.0;
  const fs::path out = fs::path(::testing::TempDir()) / ("overfit_" + std::to_string(::getpid()));
  cavla::Trainer trainer(c, out.string());
  cavla::Decomposer narrator;
  trainer.load_data({CAVLA_TEST_DATA_DIR "/episodes/bench/pick_soda_can_green.hdf5"}, narrator, {},
                    CAVLA_CONFIG_DIR "/depth/default.yaml", 8);
  const cavla::TrainSummary s = trainer.run();
  for (const auto& m : s.metrics) {
    std::printf("step %d: val L1 %.4f, position %.2f cm, gripper %.3f\n", m.step, *m.val_l1, *m.val_position_cm,
                *m.val_gripper_accuracy);
  }
  EXPECT_LT(*s.metrics.back().val_l1, 0.01);
}
