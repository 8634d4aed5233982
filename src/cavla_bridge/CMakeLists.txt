cmake_minimum_required(VERSION 3.16)
project(cavla_bridge VERSION 0.1.0 LANGUAGES CXX)

find_package(cavla_common REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(fastcdr REQUIRED)
find_package(fastrtps REQUIRED)
find_program(FASTDDSGEN fastddsgen REQUIRED)
include(GNUInstallDirs)
set(CMAKE_INSTALL_RPATH_USE_LINK_PATH ON)

# ROS 2 message types, generated at build time with fastddsgen -typeros2 (type names
# <pkg>::msg::dds_::<Name>_). fastddsgen regenerates every included IDL beside its output, and it
# preprocesses each IDL, included ones too, into <temp dir>/<Name>.idl.cc, /tmp by default. So that
# parallel jobs (and concurrent builds on one machine) never write or read each other's files, each
# run gets its own output and temp directory, and only its own four files are copied into the
# generated tree, which is the include root.
set(IDL_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/idl)
set(GEN_ROOT ${CMAKE_CURRENT_BINARY_DIR}/generated)
set(GEN_SCRATCH ${CMAKE_CURRENT_BINARY_DIR}/fastddsgen)
file(GLOB_RECURSE IDL_FILES RELATIVE ${IDL_ROOT} CONFIGURE_DEPENDS ${IDL_ROOT}/*.idl)
set(GENERATED_SOURCES)
foreach(idl IN LISTS IDL_FILES)
  get_filename_component(dir ${idl} DIRECTORY)
  get_filename_component(name ${idl} NAME_WE)
  set(out ${GEN_ROOT}/${dir})
  set(scratch ${GEN_SCRATCH}/${dir}/${name})
  set(own ${name}.cxx ${name}.h ${name}PubSubTypes.cxx ${name}PubSubTypes.h)
  list(TRANSFORM own PREPEND ${scratch}/ OUTPUT_VARIABLE scratch_files)
  list(TRANSFORM own PREPEND ${out}/ OUTPUT_VARIABLE files)
  add_custom_command(
    OUTPUT ${files}
    # fastddsgen fails on a missing directory
    COMMAND ${CMAKE_COMMAND} -E make_directory ${scratch}/tmp ${out}
    COMMAND ${FASTDDSGEN} -typeros2 -cs -replace -t ${scratch}/tmp -I ${IDL_ROOT} -d ${scratch}
            ${IDL_ROOT}/${idl} > /dev/null
    COMMAND ${CMAKE_COMMAND} -E copy ${scratch_files} ${out}
    DEPENDS ${IDL_ROOT}/${idl}
    COMMENT "fastddsgen ${idl}"
    VERBATIM)
  list(APPEND GENERATED_SOURCES ${out}/${name}.cxx ${out}/${name}PubSubTypes.cxx)
endforeach()

# The generated code, private to the bridge: no Fast DDS type reaches its public headers.
add_library(cavla_bridge_messages STATIC ${GENERATED_SOURCES})
set_target_properties(cavla_bridge_messages PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_include_directories(cavla_bridge_messages SYSTEM PUBLIC $<BUILD_INTERFACE:${GEN_ROOT}>)
target_link_libraries(cavla_bridge_messages PUBLIC fastcdr fastrtps)
# Generated code is not ours to warn about.
target_compile_options(cavla_bridge_messages PRIVATE -w)

cavla_add_library(cavla_bridge
  src/participant.cpp
  src/convert.cpp
  src/publishers.cpp
  src/subscribers.cpp
  src/controller.cpp
  src/echo.cpp
  src/bench.cpp
  src/subprocess.cpp)
target_link_libraries(cavla_bridge PUBLIC cavla_common::cavla_common Eigen3::Eigen
  PRIVATE $<BUILD_INTERFACE:cavla_bridge_messages> fastrtps fastcdr)

include(CTest)
if(BUILD_TESTING)
  cavla_add_tests(cavla_bridge_tests LINK cavla_bridge cavla_bridge_messages SOURCES
    test/test_convert.cpp test/test_controller.cpp test/test_transport.cpp test/test_security.cpp)
  target_link_libraries(cavla_bridge_tests PRIVATE fastrtps fastcdr)
  target_include_directories(cavla_bridge_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_compile_definitions(cavla_bridge_tests PRIVATE CAVLA_BRIDGE_PEER="$<TARGET_FILE:cavla_bridge_peer>"
    CAVLA_SCRIPTS_DIR="${CMAKE_CURRENT_SOURCE_DIR}/../../scripts")
  # The other process of the two-process tests.
  add_executable(cavla_bridge_peer test/peer.cpp)
  cavla_target_defaults(cavla_bridge_peer)
  target_link_libraries(cavla_bridge_peer PRIVATE cavla_bridge cavla_bridge_messages)
  target_include_directories(cavla_bridge_peer PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_compile_definitions(cavla_bridge_peer PRIVATE CAVLA_CONFIG_DIR="${CMAKE_CURRENT_SOURCE_DIR}/../../configs")
  add_dependencies(cavla_bridge_tests cavla_bridge_peer)
endif()

cavla_add_examples(cavla_bridge 01_controller_endpoint)
cavla_install_library(cavla_bridge DEPENDENCIES cavla_common Eigen3 fastcdr fastrtps)
