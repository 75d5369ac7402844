file(GLOB ROD_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(rod ${ROD_CLI_SOURCES})
# rod_server_core: `rod farm` runs the scheduler in its own process (DESIGN.md: nothing
# depends on client; the client may use the server's library).
target_link_libraries(rod PRIVATE rod_lib rod_image_files rod_farm rod_server_core rod_warnings CLI11::CLI11
                      nlohmann_json::nlohmann_json)
add_dependencies(rod rod-worker)

add_subdirectory(python)
