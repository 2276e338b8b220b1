# Dashboard: real HTTP GETs (cpp-httplib client) in one test, headless Chromium in another.
find_package(PkgConfig REQUIRED)
pkg_check_modules(CPPHTTPLIB_TEST REQUIRED IMPORTED_TARGET cpp-httplib)
find_program(OCC4D_CHROMIUM NAMES chromium chromium-browser)

occ4d_add_test(test_dashboard_http
  SOURCES test_dashboard_http.cpp
  LIBS occ4d::dashboard PkgConfig::CPPHTTPLIB_TEST nlohmann_json::nlohmann_json Threads::Threads)

# Chromium needs a few seconds per run on a loaded machine; the cases run one browser each.
occ4d_add_test(test_dashboard_browser
  SOURCES test_dashboard_browser.cpp
  LABELS tools
  LIBS occ4d::dashboard occ4d::render Threads::Threads
  DEFINITIONS OCC4D_CHROMIUM="${OCC4D_CHROMIUM}")
