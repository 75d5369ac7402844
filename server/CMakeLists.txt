# rod-server, the scheduler: rpc/ (gRPC adapters) -> scheduler/ (jobs, leases, dispatch,
# cache hub, frame assembly) -> store/ (SQLite + blob directory).


file(GLOB ROD_STORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/store/*.cpp)
add_library(rod_store STATIC ${ROD_STORE_SOURCES} store/job_store.h)
target_include_directories(rod_store PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(rod_store PUBLIC rod_lib PRIVATE rod_warnings SQLite::SQLite3)

file(GLOB ROD_SCHEDULER_SOURCES CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/scheduler/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/rpc/*.cpp)
add_library(rod_server_core STATIC ${ROD_SCHEDULER_SOURCES})
target_include_directories(rod_server_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(rod_server_core PUBLIC rod_store rod_farm rod_image_files gRPC::grpc++ gRPC::grpc++_reflection
                      PRIVATE rod_warnings nlohmann_json::nlohmann_json)

add_executable(rod-server main.cpp)
target_link_libraries(rod-server PRIVATE rod_server_core rod_warnings CLI11::CLI11
                      gRPC::grpc++_reflection)
