#include <gtest/gtest.h>

#include <cavla_common/errors.hpp>
#include <cavla_roi/entities.hpp>
#include <filesystem>
#include <fstream>
#include <set>

namespace fs = std::filesystem;

namespace {

const cavla::EntityExtractor& extractor() {
  static const cavla::EntityExtractor e(cavla::Lexicon::load(CAVLA_CONFIG_DIR "/lexicon.yaml"));
  return e;
}

std::set<std::string> found(const cavla::Entities& e) {
  std::set<std::string> s;
  for (const auto& x : e.objects) s.insert(x.instance);
  for (const auto& x : e.locations) s.insert(x.instance);
  return s;
}

/// Over a set of tasks: every instance of `truth` found, and the share of found ones in truth.
struct Score {
  int truth = 0, hits = 0, found = 0;
  void add(const std::set<std::string>& t, const std::set<std::string>& f) {
    truth += static_cast<int>(t.size());
    found += static_cast<int>(f.size());
    for (const auto& x : f) hits += t.count(x) ? 1 : 0;
  }
  double recall() const { return truth ? static_cast<double>(hits) / truth : 0.0; }
  double precision() const { return found ? static_cast<double>(hits) / found : 0.0; }
};

/// The instances a task's goal is about (tabletop10 has no :obj_of_interest): atom arguments
/// that are objects, and the owners of regions named there.
std::set<std::string> goal_instances(const cavla::TaskSpec& t) {
  std::set<std::string> s;
  for (const auto* a : t.goal.atoms()) {
    for (const auto& arg : a->arguments) {
      if (t.find_object(arg)) s.insert(arg);
      if (const auto* r = t.find_region(arg); r && t.find_object(r->target)) s.insert(r->target);
    }
  }
  return s;
}

}  // namespace

TEST(EntityExtractor, FindsEveryObjectOfInterestOfTheLiberoObjectTasks) {
  Score score;
  int files = 0;
  // The 10 LIBERO-Object files of ../shared/examples/libero_bddl, as bundled in the repository.
  for (const auto& f : fs::directory_iterator(CAVLA_TEST_DATA_DIR "/tasks/libero_object")) {
    if (f.path().extension() != ".bddl") continue;
    ++files;
    const cavla::TaskSpec task = cavla::load_bddl(f.path().string());
    const auto e = extractor().extract(task.language, cavla::Vocabulary::from_task(task));
    const std::set<std::string> truth(task.obj_of_interest.begin(), task.obj_of_interest.end());
    score.add(truth, found(e));
    for (const auto& x : truth) EXPECT_TRUE(found(e).count(x)) << task.language << ": missed " << x;
    ASSERT_EQ(e.locations.size(), 1u) << task.language;
    EXPECT_EQ(e.locations[0].type, "basket");
  }
  EXPECT_EQ(files, 10);
  std::printf("LIBERO-Object: recall %.3f, precision %.3f\n", score.recall(), score.precision());
  EXPECT_EQ(score.recall(), 1.0);
  EXPECT_GE(score.precision(), 0.9);
}

TEST(EntityExtractor, FindsTheGoalObjectsOfEveryTabletop10TaskAndCompound) {
  Score score;
  int files = 0;
  for (const auto& f : fs::directory_iterator(CAVLA_TEST_DATA_DIR "/tasks/tabletop10")) {
    if (f.path().extension() != ".bddl") continue;
    ++files;
    const cavla::TaskSpec task = cavla::load_bddl(f.path().string());
    const auto e = extractor().extract(task.language, cavla::Vocabulary::from_task(task));
    const auto truth = goal_instances(task);
    score.add(truth, found(e));
    for (const auto& x : truth) EXPECT_TRUE(found(e).count(x)) << task.language << ": missed " << x;
  }
  EXPECT_EQ(files, 30);
  std::printf("tabletop10: recall %.3f, precision %.3f\n", score.recall(), score.precision());
  EXPECT_EQ(score.recall(), 1.0);
  EXPECT_GE(score.precision(), 0.9);
}

TEST(EntityExtractor, SplitsCompoundsIntoObjectsAndTheirLocation) {
  cavla::Vocabulary v = cavla::Vocabulary::from_names({"alphabet_soup_1", "cream_cheese_1", "basket_1", "milk_1"});
  const auto e = extractor().extract("Put both the alphabet soup and the cream cheese in the basket", v);
  ASSERT_EQ(e.objects.size(), 2u);
  EXPECT_EQ(e.objects[0].instance, "alphabet_soup_1");
  EXPECT_EQ(e.objects[1].instance, "cream_cheese_1");
  ASSERT_EQ(e.locations.size(), 1u);
  EXPECT_EQ(e.locations[0].instance, "basket_1");
  EXPECT_EQ(e.locations[0].span.text, "basket");
  EXPECT_EQ(e.objects[1].span.begin, 35u);
  EXPECT_EQ(e.objects[1].span.text, "cream cheese");
}

TEST(EntityExtractor, ResolvesSynonymsAgainstWhatTheSceneHas) {
  const auto only_container = extractor().extract("pick up the soup and place it in the basket",
                                                  cavla::Vocabulary::from_names({"soup_container_1", "basket_1"}));
  ASSERT_EQ(only_container.objects.size(), 1u);
  EXPECT_EQ(only_container.objects[0].instance, "soup_container_1");
  const auto mug = extractor().extract("put the yellow and white mug on the plate",
                                       cavla::Vocabulary::from_names({"white_yellow_mug_1", "white_mug_1", "plate_1"}));
  ASSERT_EQ(mug.objects.size(), 1u);
  EXPECT_EQ(mug.objects[0].instance, "white_yellow_mug_1");
  EXPECT_EQ(mug.locations.at(0).instance, "plate_1");
  // Both soups present: the type's own longer name decides.
  const auto both = extractor().extract("pick up the alphabet soup",
                                        cavla::Vocabulary::from_names({"soup_container_1", "alphabet_soup_1"}));
  ASSERT_EQ(both.objects.size(), 1u);
  EXPECT_EQ(both.objects[0].instance, "alphabet_soup_1");
}

TEST(EntityExtractor, ASpatialModifierPicksTheRightOneOfSeveralInstances) {
  cavla::Vocabulary v;
  v.entries = {{"akita_black_bowl_1", "akita_black_bowl", "object", Eigen::Vector2d(0.5, 0.2)},
               {"akita_black_bowl_2", "akita_black_bowl", "object", Eigen::Vector2d(0.5, -0.2)},
               {"akita_black_bowl_3", "akita_black_bowl", "object", Eigen::Vector2d(0.7, 0.0)},
               {"plate_1", "plate", "object", Eigen::Vector2d(0.4, 0.0)}};
  auto first = [&](const std::string& text) { return extractor().extract(text, v).objects.at(0); };
  EXPECT_EQ(first("pick up the black bowl on the left and place it on the plate").instance, "akita_black_bowl_1");
  EXPECT_EQ(first("pick up the right black bowl and place it on the plate").instance, "akita_black_bowl_2");
  const auto back = first("pick up the black bowl at the back and place it on the plate");
  EXPECT_EQ(back.instance, "akita_black_bowl_3");
  EXPECT_EQ(back.modifier, std::optional<std::string>("back"));
  const auto none = extractor().extract("pick up the black bowl", v);
  EXPECT_EQ(none.objects.at(0).instance, "akita_black_bowl_1");
  EXPECT_FALSE(none.warnings.empty());  // ambiguous, and said so
}

TEST(EntityExtractor, FallsBackToNounPhrasesWithoutAVocabulary) {
  const auto e = extractor().extract("Pick up the red block and put it in the blue bowl", cavla::Vocabulary{});
  ASSERT_EQ(e.objects.size(), 1u);
  EXPECT_EQ(e.objects[0].instance, "red_block");
  EXPECT_EQ(e.objects[0].type, "phrase");
  ASSERT_EQ(e.locations.size(), 1u);
  EXPECT_EQ(e.locations[0].instance, "blue_bowl");
}

TEST(EntityExtractor, AnInstructionThatNamesNothingInTheSceneWarnsForTheWholeImage) {
  const auto e = extractor().extract("dance a little", cavla::Vocabulary::from_names({"ketchup_1"}));
  EXPECT_TRUE(e.empty());
  ASSERT_EQ(e.warnings.size(), 1u);
  EXPECT_NE(e.warnings[0].find("whole image"), std::string::npos);
  const auto j = e.to_json();
  EXPECT_TRUE(j["objects"].empty());
  EXPECT_EQ(j["warnings"].size(), 1u);
}

TEST(Lexicon, RejectsAMalformedFile) {
  const fs::path p = fs::path(::testing::TempDir()) / "lexicon_bad.yaml";
  std::ofstream(p) << "types:\n  soda_can: [soda]\nextra: 1\n";
  EXPECT_THROW(cavla::Lexicon::load(p.string()), cavla::ConfigError);
  std::ofstream(p) << "types:\n  soda_can: ['!!']\n";
  EXPECT_THROW(cavla::Lexicon::load(p.string()), cavla::ConfigError);
}
