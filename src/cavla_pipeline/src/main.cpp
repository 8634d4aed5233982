// `cavla`: the workspace's one executable. Verbs and their JSON outputs are documented in the
// README; every verb has --help.
#include <cavla_common/errors.hpp>
#include <cavla_common/logging.hpp>
#include <iostream>

#include "cli.hpp"

int main(int argc, char** argv) {
  CLI::App app{
      "cavla: 3D-CAVLA policy-to-trajectory workspace tools.\n"
      "Run 'cavla VERB --help' for the options of a verb."};
  app.require_subcommand(1);
  std::string log_level = "warn";
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error or off (logs go to stderr)")
      ->capture_default_str();
  cavla::cli::add_task_verbs(app);
  cavla::cli::add_episode_verbs(app);
  cavla::cli::add_waypoints_verbs(app);
  cavla::cli::add_bench_verbs(app);
  cavla::cli::add_replay_verbs(app);
  cavla::cli::add_sim_verbs(app);
  cavla::cli::add_bridge_verbs(app);
  cavla::cli::add_roi_verbs(app);
  cavla::cli::add_depth_verbs(app);
#ifdef CAVLA_HAVE_CORE
  cavla::cli::add_policy_verbs(app);
  cavla::cli::add_export_verb(app);
  cavla::cli::add_run_verb(app);
#endif
  app.parse_complete_callback([&] { cavla::set_log_level(log_level); });
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const cavla::Error& e) {
    std::cerr << "cavla: error: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    // Anything else is a bug, but the user still gets a message rather than an abort.
    std::cerr << "cavla: internal error: " << e.what() << "\n";
    return 3;
  }
  return 0;
}
