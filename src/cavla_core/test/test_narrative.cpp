#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cavla_common/config.hpp>
#include <cavla_common/task.hpp>
#include <cavla_core/narrative.hpp>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <thread>
// Last: its system headers define macros (from <resolv.h>) that break Eigen.
#include <httplib.h>

namespace fs = std::filesystem;

namespace {

bool has_step(const cavla::Narrative& n, const std::string& step) {
  return std::find(n.steps.begin(), n.steps.end(), step) != n.steps.end();
}

/// A local chat-completions server that answers every request with `answer` (or `status`).
class FakeLlmServer {
 public:
  explicit FakeLlmServer(std::string answer, int status = 200) : answer_(std::move(answer)), status_(status) {
    server_.Post("/v1/chat/completions", [this](const httplib::Request& req, httplib::Response& res) {
      ++requests;
      last_request = nlohmann::json::parse(req.body);
      if (status_ != 200) {
        res.status = status_;
        return;
      }
      const nlohmann::json body = {
          {"choices", {{{"index", 0}, {"message", {{"role", "assistant"}, {"content", answer_}}}}}}};
      res.set_content(body.dump(), "application/json");
    });
    port = server_.bind_to_any_port("127.0.0.1");
    thread_ = std::thread([this] { server_.listen_after_bind(); });
    while (!server_.is_running()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ~FakeLlmServer() { stop(); }
  void stop() {
    server_.stop();
    if (thread_.joinable()) thread_.join();
  }
  std::string url() const { return "http://127.0.0.1:" + std::to_string(port); }

  int port = 0;
  std::atomic<int> requests{0};
  nlohmann::json last_request;

 private:
  httplib::Server server_;
  std::thread thread_;
  std::string answer_;
  int status_;
};

std::vector<cavla::TaskSpec> tasks_in(const std::string& dir) {
  std::vector<cavla::TaskSpec> out;
  for (const auto& f : fs::directory_iterator(dir)) {
    if (f.path().extension() == ".bddl") out.push_back(cavla::load_bddl(f.path().string()));
  }
  return out;
}

}  // namespace

TEST(Decomposer, NarratesEveryLiberoObjectAndTabletop10Instruction) {
  cavla::Decomposer d;
  int narrated = 0;
  for (const std::string suite : {"libero_object", "tabletop10"}) {
    for (const cavla::TaskSpec& task : tasks_in(CAVLA_TEST_DATA_DIR "/tasks/" + suite)) {
      SCOPED_TRACE(task.language);
      const cavla::Narrative n = d.narrate(task.language);
      EXPECT_TRUE(n.warnings.empty()) << n.warnings.front();
      EXPECT_EQ(n.source, "decomposer");
      // Every pick-and-place: locate, grasp, lift, move over, lower, release per object.
      ASSERT_GE(n.steps.size(), 6u) << n.text();
      EXPECT_EQ(n.steps.size() % 6, 0u) << n.text();
      EXPECT_EQ(n.steps.front().rfind("locate the ", 0), 0u) << n.text();
      EXPECT_EQ(n.steps.back().rfind("release the ", 0), 0u) << n.text();
      ++narrated;
    }
  }
  EXPECT_EQ(narrated, 40);
  const cavla::Narrative ketchup = d.narrate("pick up the ketchup and place it in the basket");
  EXPECT_EQ(ketchup.text(),
            "locate the ketchup -> grasp the ketchup -> lift the ketchup -> move over the basket -> lower the ketchup "
            "into the basket -> release the ketchup");
  const cavla::Narrative both = d.narrate("Place both the sugar box and the soda can in the green area");
  EXPECT_EQ(both.steps.size(), 12u) << both.text();
  EXPECT_TRUE(has_step(both, "grasp the sugar box")) << both.text();
  EXPECT_TRUE(has_step(both, "lower the soda can into the green area")) << both.text();
}

TEST(Decomposer, NarratesNovelPhrasingsAndNeverRaises) {
  cavla::Decomposer d;
  const cavla::Narrative grab = d.narrate("Grab the milk, then drop it into the basket.");
  EXPECT_TRUE(has_step(grab, "lower the milk into the basket")) << grab.text();
  const cavla::Narrative open = d.narrate("open the top drawer of the cabinet");
  EXPECT_TRUE(has_step(open, "pull the top drawer of the cabinet open")) << open.text();
  const cavla::Narrative stove = d.narrate("turn on the stove");
  EXPECT_TRUE(has_step(stove, "press the switch to turn it on")) << stove.text();
  const cavla::Narrative close = d.narrate("close the microwave");
  EXPECT_TRUE(has_step(close, "push the microwave closed")) << close.text();
  const cavla::Narrative seq = d.narrate("put the bowl on the plate and then put the mug on the bowl");
  EXPECT_EQ(seq.steps.size(), 12u) << seq.text();
  EXPECT_TRUE(has_step(seq, "lower the mug onto the bowl")) << seq.text();
  // The entities from cavla_roi, when given, name the objects.
  cavla::NarrativeContext context{{"alphabet soup"}, {"basket"}};
  const cavla::Narrative soup = d.narrate("put the yummy alphabet soup in the basket please", context);
  EXPECT_TRUE(has_step(soup, "grasp the alphabet soup")) << soup.text();
  const cavla::Narrative odd = d.narrate("do a little dance");
  EXPECT_FALSE(odd.steps.empty());
  ASSERT_EQ(odd.warnings.size(), 1u);
  EXPECT_NE(odd.steps[2].find("do a little dance"), std::string::npos);
  EXPECT_FALSE(d.narrate("").steps.empty());
}

TEST(CacheNarrator, AnswersFromItsFileAndFallsBackWithAWarning) {
  const std::string path = (fs::path(::testing::TempDir()) / ("cot_" + std::to_string(::getpid()) + ".yaml")).string();
  cavla::Narrative n{"Pick up the Ketchup", {"find it", "take it"}, "llm", {}};
  cavla::CacheNarrator::write(path, {n});
  cavla::CacheNarrator cache(path);
  EXPECT_EQ(cache.size(), 1u);
  const cavla::Narrative hit = cache.narrate("pick up the ketchup.");
  EXPECT_EQ(hit.source, "cache");
  EXPECT_EQ(hit.steps, (std::vector<std::string>{"find it", "take it"}));
  const cavla::Narrative miss = cache.narrate("pick up the milk");
  EXPECT_EQ(miss.source, "decomposer");
  ASSERT_FALSE(miss.warnings.empty());
  EXPECT_NE(miss.warnings[0].find("not in the narrative cache"), std::string::npos);
  std::ofstream(path) << "narratives:\n  - {instruction: x}\n";
  EXPECT_THROW(cavla::CacheNarrator{path}, cavla::ConfigError);
}

TEST(LlmNarrator, AsksALocalServerOnceAndCachesTheAnswer) {
  FakeLlmServer server("Steps: 1. locate the ketchup -> 2. grasp the ketchup -> 3. lift it");
  const std::string cache_path =
      (fs::path(::testing::TempDir()) / ("llm_" + std::to_string(::getpid()) + ".yaml")).string();
  fs::remove(cache_path);
  cavla::LlmOptions o;
  o.base_url = server.url();
  o.model = "tiny";
  o.cache_path = cache_path;
  cavla::LlmNarrator llm(o);
  const cavla::Narrative n = llm.narrate("Pick up the ketchup", {{"ketchup"}, {}});
  EXPECT_EQ(n.source, "llm");
  EXPECT_TRUE(n.warnings.empty());
  EXPECT_EQ(n.steps, (std::vector<std::string>{"locate the ketchup", "grasp the ketchup", "lift it"}));
  // The request: the project's prompt, after the paper's structure.
  EXPECT_EQ(server.last_request["model"], "tiny");
  const std::string user = server.last_request["messages"][1]["content"];
  EXPECT_NE(user.find("Examples."), std::string::npos);
  EXPECT_NE(user.find("parallel gripper"), std::string::npos);
  EXPECT_NE(user.find("(ketchup)"), std::string::npos);
  EXPECT_EQ(user.substr(user.size() - 6), "Steps:");
  // Asked once; the second time (and a new client reading the cache file) sends nothing.
  llm.narrate("pick up the ketchup");
  EXPECT_EQ(llm.requests_sent(), 1);
  cavla::LlmNarrator again(o);
  EXPECT_EQ(again.narrate("pick up the ketchup").steps.size(), 3u);
  EXPECT_EQ(again.requests_sent(), 0);
  EXPECT_EQ(server.requests.load(), 1);
}

TEST(LlmNarrator, FallsBackToTheDecomposerWithAWarningWhenTheServerIsDownOrFails) {
  FakeLlmServer failing("", 500);
  cavla::LlmOptions o;
  o.base_url = failing.url();
  o.retries = 1;
  o.retry_backoff_s = 0.01;
  cavla::LlmNarrator llm(o);
  cavla::Narrative n = llm.narrate("put the soda can in the green area");
  EXPECT_EQ(n.source, "decomposer");
  ASSERT_FALSE(n.warnings.empty());
  EXPECT_NE(n.warnings[0].find("HTTP 500 after 2 attempts"), std::string::npos) << n.warnings[0];
  EXPECT_EQ(failing.requests.load(), 2);
  const std::string url = failing.url();
  failing.stop();
  o.base_url = url;
  o.timeout_s = 0.5;
  o.retries = 0;
  cavla::LlmNarrator down(o);
  n = down.narrate("put the soda can in the green area");
  EXPECT_EQ(n.source, "decomposer");
  EXPECT_NE(n.warnings[0].find("no answer from"), std::string::npos) << n.warnings[0];
  EXPECT_TRUE(has_step(n, "move over the green area"));
  o.base_url = "ftp://nowhere";
  EXPECT_THROW(cavla::LlmNarrator{o}, cavla::CoreError);
}

TEST(Narrator, ComesFromTheConfigsCotBlock) {
  auto root = cavla::ConfigNode::parse("cot: {provider: decomposer}\n");
  EXPECT_STREQ(cavla::make_narrator(root.child("cot"))->name(), "decomposer");
  root = cavla::ConfigNode::parse("cot: {provider: llm, base_url: 'http://127.0.0.1:1', timeout_s: 0.2, retries: 0}\n");
  EXPECT_STREQ(cavla::make_narrator(root.child("cot"))->name(), "llm");
  root = cavla::ConfigNode::parse("cot: {provider: oracle}\n");
  EXPECT_THROW(cavla::make_narrator(root.child("cot")), cavla::ConfigError);
}

TEST(ParseSteps, ReadsLinesArrowsNumbersAndBullets) {
  EXPECT_EQ(cavla::parse_steps("1. Locate the mug\n2) grasp it.\n- lift"),
            (std::vector<std::string>{"locate the mug", "grasp it", "lift"}));
  EXPECT_EQ(cavla::parse_steps("a -> b ->c"), (std::vector<std::string>{"a", "b", "c"}));
  EXPECT_TRUE(cavla::parse_steps("  \n ").empty());
}

TEST(Narrative, SplitsACompoundIntoOneSubtaskPerMotionAndLeavesASingleMotionWhole) {
  cavla::Decomposer d;
  const cavla::Narrative both = d.narrate("Place both the sugar box and the soda can in the green area");
  const std::vector<cavla::Narrative> parts = both.subtasks();
  ASSERT_EQ(parts.size(), 2u) << both.text();
  // Each part reads exactly as the narrative of that single pick-and-place.
  EXPECT_EQ(parts[0].text(), d.narrate("pick up the sugar box and place it in the green area").text());
  EXPECT_EQ(parts[1].text(), d.narrate("pick up the soda can and place it in the green area").text());
  EXPECT_EQ(parts[1].instruction, both.instruction);
  const cavla::Narrative one = d.narrate("pick up the ketchup and place it in the basket");
  ASSERT_EQ(one.subtasks().size(), 1u);
  EXPECT_EQ(one.subtasks()[0].text(), one.text());
  // Steps before the first "locate" stay with the first motion; no steps give the narrative itself.
  const cavla::Narrative odd{
      "x", {"look around", "locate the mug", "grasp the mug", "locate the cup", "grasp the cup"}, "cache", {}};
  ASSERT_EQ(odd.subtasks().size(), 2u);
  EXPECT_EQ(odd.subtasks()[0].steps.size(), 3u);
  EXPECT_EQ(cavla::Narrative{}.subtasks().size(), 1u);
}
