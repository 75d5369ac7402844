file(GLOB ROD_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
foreach(src ${ROD_BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE rod_lib rod_warnings benchmark::benchmark embree)
endforeach()

# The farm's dispatch throughput and lease latency (an in-process scheduler and fake
# workers on loopback).
add_executable(farm_dispatch farm_dispatch.cpp)
target_link_libraries(farm_dispatch PRIVATE rod_server_core rod_warnings)

# LD_PRELOAD library that makes rpict's random sequence depend on $RPICT_SEED, so that
# ic_peers.py can measure rpict's seed-to-seed spread as it measures RoD's.
add_library(rpict_seed MODULE rpict_seed.cpp)
target_link_libraries(rpict_seed PRIVATE rod_warnings ${CMAKE_DL_LIBS})
