// 01: parse a BDDL task and print what a simulator or planner needs from it.
//   cavla_common_01_parse_task test_data/tasks/libero_object/pick_up_the_ketchup_and_place_it_in_the_basket.bddl
#include <cavla_common/errors.hpp>
#include <cavla_common/task.hpp>
#include <iostream>

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: " << argv[0] << " FILE.bddl\n";
    return 2;
  }
  try {
    const cavla::TaskSpec task = cavla::load_bddl(argv[1]);
    std::cout << "instruction: " << task.language << "\n";
    for (const auto& o : task.objects) std::cout << "object  " << o.name << " (" << o.type << ")\n";
    for (const auto& r : task.regions) {
      std::cout << "region  " << r.name << " on " << r.target << ", " << r.ranges.size() << " range(s)\n";
    }
    for (const cavla::Condition* atom : task.goal.atoms()) std::cout << "goal    " << atom->to_string() << "\n";
  } catch (const cavla::Error& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
