#include <gtest/gtest.h>

#include <cavla_common/errors.hpp>
#include <cavla_common/task.hpp>
#include <filesystem>

namespace fs = std::filesystem;
using cavla::Condition;
using cavla::parse_bddl;
using cavla::ParseError;

namespace {

const fs::path kLiberoDir = fs::path(CAVLA_TEST_DATA_DIR) / "tasks" / "libero_object";

std::vector<fs::path> libero_files() {
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(kLiberoDir)) {
    if (entry.path().extension() == ".bddl") files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

// Expects `text` to fail at line:column with a message containing `fragment`.
void expect_parse_error(const std::string& text, int line, int column, const std::string& fragment) {
  try {
    parse_bddl(text, "bad.bddl");
    FAIL() << "expected a ParseError containing '" << fragment << "'";
  } catch (const ParseError& e) {
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_EQ(e.column(), column) << e.what();
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    EXPECT_EQ(std::string(e.what()).rfind("bad.bddl:" + std::to_string(line) + ":" + std::to_string(column), 0), 0u)
        << e.what();
  }
}

}  // namespace

TEST(BddlParser, ParsesAllTenLiberoObjectTasks) {
  const auto files = libero_files();
  ASSERT_EQ(files.size(), 10u);
  for (const auto& f : files) {
    SCOPED_TRACE(f.string());
    const cavla::TaskSpec task = cavla::load_bddl(f.string());
    EXPECT_EQ(task.domain, "robosuite");
    EXPECT_EQ(task.problem_name, "LIBERO_Floor_Manipulation");
    EXPECT_FALSE(task.language.empty());
    EXPECT_EQ(task.objects.size(), 7u);
    EXPECT_EQ(task.fixtures.size(), 1u);
    EXPECT_EQ(task.regions.size(), 8u);
    ASSERT_EQ(task.obj_of_interest.size(), 2u);
    EXPECT_EQ(task.init.size(), 7u);
    // Every goal names the object of interest and the basket's contain region.
    const auto atoms = task.goal.atoms();
    ASSERT_EQ(atoms.size(), 1u);
    EXPECT_EQ(atoms[0]->predicate, "In");
    EXPECT_EQ(atoms[0]->arguments.at(0), task.obj_of_interest[0]);
    EXPECT_EQ(atoms[0]->arguments.at(1), "basket_1_contain_region");
    EXPECT_NE(task.find_region("basket_1_contain_region"), nullptr);
    // Every init predicate refers to declared instances and regions.
    for (const auto& c : task.init) {
      ASSERT_EQ(c.kind, Condition::Kind::kAtom);
      EXPECT_NE(task.find_object(c.arguments.at(0)), nullptr) << c.to_string();
      EXPECT_NE(task.find_region(c.arguments.at(1)), nullptr) << c.to_string();
    }
  }
}

TEST(BddlParser, ReadsRegionsObjectsAndGoalOfTheKetchupTask) {
  const auto task = cavla::load_bddl((kLiberoDir / "pick_up_the_ketchup_and_place_it_in_the_basket.bddl").string());
  EXPECT_EQ(task.language, "Pick the ketchup and place it in the basket");
  const cavla::Region* bin = task.find_region("floor_bin_region");
  ASSERT_NE(bin, nullptr);
  EXPECT_EQ(bin->target, "floor");
  EXPECT_EQ(bin->local_name, "bin_region");
  ASSERT_EQ(bin->ranges.size(), 1u);
  EXPECT_DOUBLE_EQ(bin->ranges[0][0], -0.01);
  EXPECT_DOUBLE_EQ(bin->ranges[0][1], 0.25);
  EXPECT_DOUBLE_EQ(bin->ranges[0][2], 0.01);
  EXPECT_DOUBLE_EQ(bin->ranges[0][3], 0.27);
  const cavla::Region* other = task.find_region("floor_other_object_region_0");
  ASSERT_NE(other, nullptr);
  EXPECT_DOUBLE_EQ(other->ranges[0][0], 0.025);
  EXPECT_DOUBLE_EQ(other->ranges[0][1], -0.125);
  const cavla::Region* contain = task.find_region("basket_1_contain_region");
  ASSERT_NE(contain, nullptr);
  EXPECT_EQ(contain->target, "basket_1");
  EXPECT_TRUE(contain->ranges.empty());
  ASSERT_NE(task.find_object("ketchup_1"), nullptr);
  EXPECT_EQ(task.find_object("ketchup_1")->type, "ketchup");
  EXPECT_EQ(task.find_fixture("floor")->type, "floor");
  EXPECT_EQ(task.goal.to_string(), "(And (In ketchup_1 basket_1_contain_region))");
  EXPECT_EQ(task.init[0].to_string(), "(On ketchup_1 floor_target_object_region)");
}

TEST(BddlParser, AcceptsNestedGoalsYawRotationRgbaCommentsAndSharedTypes) {
  const std::string text = R"((define (problem KITCHEN_SCENE10) ; a comment
  (:domain robosuite)
  (:requirements :typing)
  (:language Stack two butter together)
  (:regions
    (top_region (:target wooden_cabinet_1) (:ranges ((-0.1 -0.1 0.1 0.1))) (:yaw_rotation ((0.0 3.14))) (:rgba (0 0 1 0.5))))
  (:fixtures main_table - table wooden_cabinet_1 - wooden_cabinet)
  (:objects butter_1 butter_2 - butter)
  (:obj_of_interest butter_1 butter_2 wooden_cabinet_1)
  (:scene_properties (floor_style (:floor light-gray) (:wall white)))
  (:init (Open wooden_cabinet_1_top_region) (Not (On butter_1 butter_2)))
  (:goal (And (Or (On butter_2 butter_1) (On butter_1 butter_2)) (In butter_2 wooden_cabinet_1_top_region) (Not (Open wooden_cabinet_1_top_region))))
))";
  const auto task = parse_bddl(text);
  ASSERT_EQ(task.objects.size(), 2u);
  EXPECT_EQ(task.objects[1].name, "butter_2");
  EXPECT_EQ(task.objects[1].type, "butter");
  ASSERT_EQ(task.fixtures.size(), 2u);
  EXPECT_EQ(task.fixtures[1].type, "wooden_cabinet");
  ASSERT_EQ(task.regions.size(), 1u);
  EXPECT_EQ(task.regions[0].name, "wooden_cabinet_1_top_region");
  ASSERT_TRUE(task.regions[0].yaw_rotation_rad.has_value());
  EXPECT_DOUBLE_EQ((*task.regions[0].yaw_rotation_rad)[1], 3.14);
  ASSERT_TRUE(task.regions[0].rgba.has_value());
  EXPECT_DOUBLE_EQ((*task.regions[0].rgba)[3], 0.5);
  EXPECT_EQ(task.requirements, std::vector<std::string>{":typing"});
  EXPECT_EQ(task.scene_properties.at("floor_style.floor"), "light-gray");
  ASSERT_EQ(task.init.size(), 2u);
  EXPECT_EQ(task.init[1].kind, Condition::Kind::kNot);
  EXPECT_EQ(task.goal.children.size(), 3u);
  EXPECT_EQ(task.goal.children[0].kind, Condition::Kind::kOr);
  EXPECT_EQ(task.goal.atoms().size(), 4u);
  EXPECT_EQ(task.goal.to_string(),
            "(And (Or (On butter_2 butter_1) (On butter_1 butter_2)) (In butter_2 wooden_cabinet_1_top_region) "
            "(Not (Open wooden_cabinet_1_top_region)))");
}

TEST(BddlParser, WrapsABareGoalInAnd) {
  const auto task = parse_bddl("(define (problem p) (:objects a - box) (:goal (On a table)))");
  EXPECT_EQ(task.goal.kind, Condition::Kind::kAnd);
  EXPECT_EQ(task.goal.to_string(), "(And (On a table))");
}

TEST(BddlParser, ReportsLineAndColumnOfAnUnclosedParenthesis) {
  expect_parse_error("(define (problem p)\n  (:objects a - box\n  (:goal (And (On a b))))", 1, 1, "never closed");
}

TEST(BddlParser, ReportsLineAndColumnOfAStrayClosingParenthesis) {
  expect_parse_error("(define (problem p))\n   )", 2, 4, "unexpected text after");
  expect_parse_error(")", 1, 1, "unbalanced ')'");
}

TEST(BddlParser, ReportsAnUnknownSectionWithItsPosition) {
  expect_parse_error("(define (problem p)\n  (:domain robosuite)\n    (:bogus a b))", 3, 6, "unknown section ':bogus'");
}

TEST(BddlParser, ReportsBadNumbersAndUnknownRegionAttributes) {
  expect_parse_error("(define (problem p)\n (:regions (r (:target floor) (:ranges ((0 0 x 1))))))", 2, 46,
                     "expected a number, found 'x'");
  expect_parse_error("(define (problem p)\n (:regions (r (:target floor) (:colour red))))", 2, 32,
                     "unknown region attribute ':colour'");
  expect_parse_error("(define (problem p)\n (:regions (r (:ranges ((0 0 1 1))))))", 2, 12, "has no (:target NAME)");
}

TEST(BddlParser, RejectsDuplicateSectionsUndeclaredInterestAndEmptyInput) {
  expect_parse_error("(define (problem p) (:objects a - box) (:objects b - box))", 1, 40, "appears twice");
  expect_parse_error("(define (problem p) (:objects a - box) (:obj_of_interest zz))", 1, 1, "'zz' is not a declared");
  expect_parse_error("  ; only a comment\n", 2, 1, "empty document");
  expect_parse_error("(problem p)", 1, 1, "expected '(define");
}

TEST(BddlParser, ReportsAMissingFile) { EXPECT_THROW(cavla::load_bddl("/nonexistent/task.bddl"), cavla::Error); }
