# rod_client: a Python client of the farm (rod.v1). Its stubs are generated at build time
# from the same protos as rod_proto, by protoc and Debian's grpc_python_plugin, into
# ${CMAKE_CURRENT_BINARY_DIR}/generated (rod/v1/*_pb2.py, *_pb2_grpc.py). The library
# itself is plain Python and is used from the source tree.
set(ROD_PYTHON_STUBS_DIR ${CMAKE_CURRENT_BINARY_DIR}/generated)

if(Protobuf_PROTOC_EXECUTABLE)
  set(ROD_PYTHON_PROTOC ${Protobuf_PROTOC_EXECUTABLE})
else()
  find_program(ROD_PYTHON_PROTOC protoc)
endif()
find_program(ROD_GRPC_PYTHON_PLUGIN grpc_python_plugin)

if(NOT ROD_PYTHON_PROTOC OR NOT ROD_GRPC_PYTHON_PLUGIN)
  message(STATUS "rod_client (Python): no protoc or grpc_python_plugin; Python stubs and "
                 "the python_client test are skipped")
  return()
endif()

set(ROD_PYTHON_PROTO_DIR ${PROJECT_SOURCE_DIR}/proto)
set(ROD_PYTHON_PROTO_FILES)
set(ROD_PYTHON_STUB_FILES ${ROD_PYTHON_STUBS_DIR}/rod/__init__.py ${ROD_PYTHON_STUBS_DIR}/rod/v1/__init__.py)
foreach(name settings blob_service render_service worker_service cache_peer_service)
  list(APPEND ROD_PYTHON_PROTO_FILES ${ROD_PYTHON_PROTO_DIR}/rod/v1/${name}.proto)
  list(APPEND ROD_PYTHON_STUB_FILES ${ROD_PYTHON_STUBS_DIR}/rod/v1/${name}_pb2.py
                                    ${ROD_PYTHON_STUBS_DIR}/rod/v1/${name}_pb2_grpc.py)
endforeach()

# protoc writes rod/v1/ under --python_out; the empty __init__.py files make `rod` and
# `rod.v1` regular packages, so that no other `rod` on sys.path merges into them.
add_custom_command(
  OUTPUT ${ROD_PYTHON_STUB_FILES}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${ROD_PYTHON_STUBS_DIR}/rod/v1
  COMMAND ${ROD_PYTHON_PROTOC} -I${ROD_PYTHON_PROTO_DIR}
          --python_out=${ROD_PYTHON_STUBS_DIR}
          --grpc_python_out=${ROD_PYTHON_STUBS_DIR}
          --plugin=protoc-gen-grpc_python=${ROD_GRPC_PYTHON_PLUGIN}
          ${ROD_PYTHON_PROTO_FILES}
  COMMAND ${CMAKE_COMMAND} -E touch ${ROD_PYTHON_STUBS_DIR}/rod/__init__.py
                                    ${ROD_PYTHON_STUBS_DIR}/rod/v1/__init__.py
  DEPENDS ${ROD_PYTHON_PROTO_FILES}
  COMMENT "Generating the Python stubs of rod.v1"
  VERBATIM)
add_custom_target(rod_python_stubs ALL DEPENDS ${ROD_PYTHON_STUB_FILES})

# The test starts a real rod-server and rod-worker on loopback. Debian's python3 has
# python3-grpcio and python3-protobuf; a pyenv python3 earlier on PATH may not.
set(ROD_PYTHON3 /usr/bin/python3 CACHE FILEPATH "Python 3 with grpcio and protobuf, for the python_client test")

function(rod_python_client_add_test source_dir stubs_dir)
  if(NOT TARGET rod-server OR NOT TARGET rod-worker)
    message(STATUS "rod_client (Python): no rod-server/rod-worker target; the python_client test is skipped")
    return()
  endif()
  add_test(NAME python_client
           COMMAND ${ROD_PYTHON3} -m unittest discover -s ${source_dir}/tests -v)
  set_tests_properties(python_client PROPERTIES
    TIMEOUT 300
    ENVIRONMENT "PYTHONPATH=${stubs_dir}:${source_dir};ROD_SERVER=$<TARGET_FILE:rod-server>;ROD_WORKER=$<TARGET_FILE:rod-worker>;ROD_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endfunction()

# The top-level CMakeLists calls enable_testing() after add_subdirectory(client), and
# CMake drops the tests of a directory created before that. So the test is added at the
# end of the top-level directory (arguments expanded now, hence EVAL), which works in
# either order; there the targets of every directory exist too.
if(ROD_BUILD_TESTS)
  cmake_language(EVAL CODE
    "cmake_language(DEFER DIRECTORY [[${PROJECT_SOURCE_DIR}]] CALL rod_python_client_add_test [[${CMAKE_CURRENT_SOURCE_DIR}]] [[${ROD_PYTHON_STUBS_DIR}]])")
endif()
