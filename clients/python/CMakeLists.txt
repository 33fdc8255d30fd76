# The Python client's generated protocol module: build/python/wheelgait_pb2.py.
find_package(Protobuf 3.12 REQUIRED)
set(WHEELGAIT_PY_OUT ${CMAKE_BINARY_DIR}/python)
set(proto_dir ${PROJECT_SOURCE_DIR}/proto/wheelgait/v1)
add_custom_command(
  OUTPUT ${WHEELGAIT_PY_OUT}/wheelgait_pb2.py
  COMMAND ${CMAKE_COMMAND} -E make_directory ${WHEELGAIT_PY_OUT}
  COMMAND protobuf::protoc --python_out=${WHEELGAIT_PY_OUT} -I ${proto_dir}
          ${proto_dir}/wheelgait.proto
  DEPENDS ${proto_dir}/wheelgait.proto
  COMMENT "Generating the Python protocol module")
add_custom_target(wheelgait_python_proto ALL DEPENDS ${WHEELGAIT_PY_OUT}/wheelgait_pb2.py)
