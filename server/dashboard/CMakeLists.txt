# server/dashboard/: live HTML dashboard + Prometheus /metrics over cpp-httplib -> occ4d::dashboard.
# Debian's libcpp-httplib-dev is the compiled flavour: link the library and take its defines
# (OpenSSL / zlib / brotli support) from pkg-config, or the header and library disagree.
find_package(PkgConfig REQUIRED)
pkg_check_modules(CPPHTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

add_library(occ4d_dashboard
  src/dashboard.cpp
  src/metrics_text.cpp
  src/page.cpp)
add_library(occ4d::dashboard ALIAS occ4d_dashboard)
target_include_directories(occ4d_dashboard PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# PUBLIC model_core: the API returns occ4d::Status (occ4d/model/status.hpp).
target_link_libraries(occ4d_dashboard
  PUBLIC occ4d::model_core
  PRIVATE PkgConfig::CPPHTTPLIB nlohmann_json::nlohmann_json Threads::Threads)
occ4d_target_options(occ4d_dashboard)
