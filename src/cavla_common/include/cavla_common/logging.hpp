#pragma once
/// @file logging.hpp
/// The workspace logger (spdlog). Everything logs to stderr so that stdout stays
/// machine-readable for the JSON outputs of the command line.

#include <spdlog/spdlog.h>

#include <memory>
#include <string>

namespace cavla {

/// The shared logger named "cavla".
std::shared_ptr<spdlog::logger> logger();

/// Sets the level from "trace", "debug", "info", "warn", "error" or "off".
/// Throws InvalidArgument on any other name.
void set_log_level(const std::string& level);

}  // namespace cavla
