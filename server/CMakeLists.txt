# The ZeroMQ server: everything but main in `wheelgait::server_lib`, and `wheelgait-server`.
find_package(cppzmq REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SODIUM REQUIRED IMPORTED_TARGET libsodium)

add_library(wheelgait_server_lib STATIC
  bounded_parse.cc codec.cc curve.cc dispatch.cc logging.cc options.cc request_digest.cc
  scheduler.cc server.cc session.cc state_mac.cc worker.cc)
# Issue 17: ipc socket files, connection tracking.
target_sources(wheelgait_server_lib PRIVATE connections.cc ipc_path.cc)
add_library(wheelgait::server_lib ALIAS wheelgait_server_lib)
target_include_directories(wheelgait_server_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(wheelgait_server_lib PUBLIC wheelgait::env wheelgait::proto cppzmq
                      Threads::Threads PRIVATE PkgConfig::SODIUM wheelgait_warnings)

add_executable(wheelgait-server main.cc)
target_link_libraries(wheelgait-server PRIVATE wheelgait_server_lib wheelgait_warnings)
