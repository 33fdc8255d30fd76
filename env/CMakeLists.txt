# The model and RL environment library: no I/O, no protobuf.
file(GLOB WHEELGAIT_ENV_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
# Development aid: leave out sources matching a regex (e.g. work in progress elsewhere).
if(WHEELGAIT_EXCLUDE_SOURCES)
  list(FILTER WHEELGAIT_ENV_SOURCES EXCLUDE REGEX "${WHEELGAIT_EXCLUDE_SOURCES}")
endif()
add_library(wheelgait_env ${WHEELGAIT_ENV_SOURCES})
add_library(wheelgait::env ALIAS wheelgait_env)
target_include_directories(wheelgait_env PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(wheelgait_env PUBLIC Eigen3::Eigen Boost::headers Threads::Threads
                      PRIVATE wheelgait_warnings)

# The command-line program: a thin front end over the library.
file(GLOB WHEELGAIT_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cc)
list(REMOVE_ITEM WHEELGAIT_CLI_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/cli/main.cc)
add_library(wheelgait_cli STATIC ${WHEELGAIT_CLI_SOURCES})
target_include_directories(wheelgait_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(wheelgait_cli PUBLIC wheelgait::env PRIVATE wheelgait_warnings)
add_executable(wheelgait cli/main.cc)
target_link_libraries(wheelgait PRIVATE wheelgait_cli wheelgait_warnings)
