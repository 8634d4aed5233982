cmake_minimum_required(VERSION 3.16)
project(cavla_pipeline VERSION 0.1.0 LANGUAGES CXX)

find_package(cavla_common REQUIRED)
find_package(cavla_waypoints REQUIRED)
find_package(cavla_sim REQUIRED)
find_package(cavla_depth REQUIRED)
find_package(cavla_bridge REQUIRED)
find_package(cavla_roi REQUIRED)
# The encoder (libtorch) is absent in sanitizer builds; `bench depth` then says so.
find_package(cavla_depth_encoder QUIET)
# The policy (libtorch), absent in sanitizer builds: `train` and `bench policy` join when it is there.
find_package(cavla_core QUIET)
find_package(CLI11 REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio)
include(GNUInstallDirs)

# Installed binaries find the workspace's libraries without LD_LIBRARY_PATH.
set(CMAKE_INSTALL_RPATH_USE_LINK_PATH ON)

add_executable(cavla
  src/main.cpp
  src/chunk_execution.cpp
  src/cli_bridge.cpp
  src/cli_depth.cpp
  src/cli_episode.cpp
  src/cli_replay.cpp
  src/cli_roi.cpp
  src/cli_serve.cpp
  src/cli_sim.cpp
  src/cli_task.cpp
  src/cli_waypoints.cpp
  src/plot.cpp
  src/recorded.cpp
  src/task_roi.cpp
  src/progress.cpp)
cavla_target_defaults(cavla)
target_compile_definitions(cavla PRIVATE CAVLA_BUILD_TYPE="${CMAKE_BUILD_TYPE}")
target_link_libraries(cavla PRIVATE cavla_common::cavla_common cavla_waypoints::cavla_waypoints cavla_sim::cavla_sim cavla_depth::cavla_depth cavla_bridge::cavla_bridge cavla_roi::cavla_roi CLI11::CLI11 opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio)
target_include_directories(cavla SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
if(cavla_depth_encoder_FOUND)
  # No libtorch header is compiled here: DepthEncoder keeps torch behind a pimpl.
  target_sources(cavla PRIVATE src/cli_bench_depth.cpp)
  target_compile_definitions(cavla PRIVATE CAVLA_HAVE_DEPTH_ENCODER=1)
  target_link_libraries(cavla PRIVATE cavla_depth_encoder::cavla_depth_encoder)
endif()

if(cavla_core_FOUND)
  target_sources(cavla PRIVATE src/cli_policy.cpp src/learned_policy.cpp src/cli_bench_pipeline.cpp src/cli_run.cpp)
  target_compile_definitions(cavla PRIVATE CAVLA_HAVE_CORE=1)
  target_link_libraries(cavla PRIVATE cavla_core::cavla_core)
endif()

include(CTest)
if(BUILD_TESTING)
  cavla_add_tests(cavla_pipeline_cli_tests LINK cavla_common::cavla_common SOURCES test/test_cli.cpp)
  target_compile_definitions(cavla_pipeline_cli_tests PRIVATE CAVLA_EXE="$<TARGET_FILE:cavla>")
  add_dependencies(cavla_pipeline_cli_tests cavla)
  # The loop's private pieces that need no libtorch, tested on their own.
  cavla_add_tests(cavla_pipeline_unit_tests LINK cavla_common::cavla_common
                  SOURCES test/test_chunk_execution.cpp src/chunk_execution.cpp)
  target_include_directories(cavla_pipeline_unit_tests PRIVATE src)
  if(cavla_core_FOUND)
    target_compile_definitions(cavla_pipeline_cli_tests PRIVATE CAVLA_HAVE_CORE=1)
    # cavla_core's mirrored samples against the robot model (no libtorch header: policy_config.hpp).
    cavla_add_tests(cavla_pipeline_mirror_tests LINK cavla_core::cavla_core cavla_waypoints::cavla_waypoints
                    SOURCES test/test_mirror.cpp)
  endif()
endif()

install(TARGETS cavla RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
