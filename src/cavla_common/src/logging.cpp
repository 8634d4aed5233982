#include "cavla_common/logging.hpp"

#include <spdlog/sinks/stdout_color_sinks.h>

#include "cavla_common/errors.hpp"

namespace cavla {

std::shared_ptr<spdlog::logger> logger() {
  // Function-local static: created on first use, thread-safe, shared by every package.
  static std::shared_ptr<spdlog::logger> instance = [] {
    auto existing = spdlog::get("cavla");
    if (existing) return existing;
    auto l = spdlog::stderr_color_mt("cavla");
    l->set_pattern("[%H:%M:%S.%e] [%^%l%$] %v");
    return l;
  }();
  return instance;
}

void set_log_level(const std::string& level) {
  const auto parsed = spdlog::level::from_str(level);
  // from_str maps unknown names to "off"; only accept "off" when it was asked for.
  if (parsed == spdlog::level::off && level != "off") {
    throw InvalidArgument("log level '" + level + "': expected trace, debug, info, warn, error or off");
  }
  logger()->set_level(parsed);
}

}  // namespace cavla
