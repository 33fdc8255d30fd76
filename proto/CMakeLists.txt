# The wire protocol: generated C++ in a static library, `wheelgait::proto`.
find_package(Protobuf 3.12 REQUIRED)

add_library(wheelgait_proto STATIC ${CMAKE_CURRENT_SOURCE_DIR}/wheelgait/v1/wheelgait.proto)
add_library(wheelgait::proto ALIAS wheelgait_proto)
set(WHEELGAIT_PROTO_OUT ${CMAKE_CURRENT_BINARY_DIR}/generated)
file(MAKE_DIRECTORY ${WHEELGAIT_PROTO_OUT})
protobuf_generate(TARGET wheelgait_proto LANGUAGE cpp
                  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
                  PROTOC_OUT_DIR ${WHEELGAIT_PROTO_OUT})
target_include_directories(wheelgait_proto PUBLIC $<BUILD_INTERFACE:${WHEELGAIT_PROTO_OUT}>)
target_link_libraries(wheelgait_proto PUBLIC protobuf::libprotobuf)
set_target_properties(wheelgait_proto PROPERTIES POSITION_INDEPENDENT_CODE ON)
