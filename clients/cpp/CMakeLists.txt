# The C++ client library (`wheelgait::client`) and the demo program the README runs.
find_package(cppzmq REQUIRED)

add_library(wheelgait_client STATIC src/client.cc)
add_library(wheelgait::client ALIAS wheelgait_client)
target_include_directories(wheelgait_client PUBLIC
                           $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(wheelgait_client PUBLIC wheelgait::proto PRIVATE cppzmq wheelgait_warnings)

add_executable(wheelgait-demo-client examples/demo_client.cc)
target_link_libraries(wheelgait-demo-client PRIVATE wheelgait_client wheelgait_warnings)
