// DDS Security between processes: PKI-DH authentication, signed access control, AES-GCM.
#include <gtest/gtest.h>

#include <cavla_bridge/endpoints.hpp>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <system_error>
#include <thread>

#include "bridge_test_util.hpp"
#include "subprocess.hpp"

namespace {

namespace fs = std::filesystem;

/// Certificates from scripts/make_dds_certs.sh: ours (policy, controller) and another CA's.
struct Certificates {
  fs::path ours, other;
  Certificates() {
    const fs::path base = fs::path(::testing::TempDir()) / ("cavla_dds_certs_" + std::to_string(::getpid()));
    ours = base / "ours";
    other = base / "other";
    const std::string script = CAVLA_SCRIPTS_DIR "/make_dds_certs.sh";
    if (std::system((script + " " + ours.string() + " policy controller > /dev/null").c_str()) != 0 ||
        std::system((script + " --ca-name 'Other CA' " + other.string() + " intruder > /dev/null").c_str()) != 0) {
      throw std::runtime_error("make_dds_certs.sh failed");
    }
  }
  ~Certificates() {
    std::error_code ignored;  // made again by every run: nothing to keep
    fs::remove_all(ours.parent_path(), ignored);
  }
};

const Certificates& certificates() {
  static const Certificates c;
  return c;
}

cavla::Subprocess secure_controller(double seconds) {
  return cavla::Subprocess({CAVLA_BRIDGE_PEER, "controller", "--domain", std::to_string(cavla::test::test_domain()),
                            "--seconds", std::to_string(seconds), "--secure", certificates().ours.string(),
                            "--identity", "controller"});
}

bool receives_state_within(cavla::Participant& p, double seconds) {
  cavla::StateSubscriber states(p);
  return states.wait_for_message(seconds);
}

}  // namespace

TEST(Security, AnAuthorizedParticipantExchangesCommandsAndStatesEncrypted) {
  auto controller = secure_controller(5.0);
  ASSERT_EQ(controller.line(), "ready");
  cavla::BridgeOptions o = cavla::test::bridge_options("policy");
  o.security = cavla::SecurityFiles::from_directory(certificates().ours.string(), "policy");
  cavla::Participant participant(o);
  cavla::PolicyLink link(participant, 0.1);
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(6);
  cavla::SendStatus s = cavla::SendStatus::kNoController;
  while (s != cavla::SendStatus::kSent && std::chrono::steady_clock::now() < end) {
    s = link.send(cavla::test::at_home(2), 1);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_EQ(s, cavla::SendStatus::kSent) << link.last_reason();
  std::string accepted;
  for (std::string l = controller.line(); !l.empty(); l = controller.line()) {
    if (l.rfind("accepted ", 0) == 0) accepted = l;
  }
  EXPECT_NE(accepted, "accepted 0") << "the controller took no trajectory";
  EXPECT_FALSE(accepted.empty());
}

TEST(Security, ParticipantsOfAnotherCaOrWithoutCertificatesReadNothingAndAreNotObeyed) {
  auto controller = secure_controller(5.0);
  ASSERT_EQ(controller.line(), "ready");
  {  // no certificate at all
    cavla::Participant open(cavla::test::bridge_options("eavesdropper"));
    EXPECT_FALSE(receives_state_within(open, 2.0));
  }
  cavla::BridgeOptions o = cavla::test::bridge_options("intruder");
  o.security = cavla::SecurityFiles::from_directory(certificates().other.string(), "intruder");
  cavla::Participant intruder(o);
  EXPECT_FALSE(receives_state_within(intruder, 2.0));
  cavla::TrajectoryPublisher publisher(intruder);
  EXPECT_FALSE(publisher.wait_for_subscribers(1, 0.5));
  for (int i = 0; i < 10; ++i) publisher.publish(cavla::test::at_home(2), 1);  // whatever it sends goes nowhere
  std::string accepted;
  for (std::string l = controller.line(); !l.empty(); l = controller.line()) {
    if (l.rfind("accepted ", 0) == 0) accepted = l;
  }
  EXPECT_EQ(accepted, "accepted 0");
}
