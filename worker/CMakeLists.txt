# rod-worker: renders leased tiles with librod, exchanges irradiance records.
file(GLOB ROD_WORKER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(FILTER ROD_WORKER_SOURCES EXCLUDE REGEX "/main\\.cpp$")
add_library(rod_worker_core STATIC ${ROD_WORKER_SOURCES})
target_include_directories(rod_worker_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(rod_worker_core PUBLIC rod_farm PRIVATE rod_warnings nlohmann_json::nlohmann_json)

add_executable(rod-worker main.cpp)
target_link_libraries(rod-worker PRIVATE rod_worker_core rod_warnings CLI11::CLI11)
