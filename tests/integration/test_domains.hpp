#pragma once
// Every DDS domain id the tests and benchmarks use, in one table. `ctest -j` runs test programs
// side by side on one host, and two servers on one domain answer (and confuse) each other's
// clients, so no two tests may share an id. A new test takes a free id here; the static_assert at
// the end refuses duplicates.
//
// Cyclone's ports are 7400 + 250 * domain + offsets (16 bits: domain <= 232). Ids from 101 up put
// the ports inside the kernel's ephemeral range (32768-60999), where any socket of any process may
// already hold one; Cyclone then takes the next participant index, which only matters to the test
// that needs every index of its domain free (ParticipantLimit, below 101).

#include <array>
#include <cstddef>

namespace occ4d::testing::domains {

// tests/integration
inline constexpr int kParticipantLimit = 90;  // its ports (29910-30230) lie below 32768
inline constexpr int kBadInput = 101;
inline constexpr int kManyClients = 102;
inline constexpr int kShutdown = 103;
inline constexpr int kBadQuery = 104;
inline constexpr int kPlanning = 105;
inline constexpr int kCancel = 106;
inline constexpr int kSampler = 107;
inline constexpr int kShutdownBusy = 108;
inline constexpr int kPlanPaths = 109;
inline constexpr int kRestartInFlight = 110;
inline constexpr int kPlanPathsLearned = 116;
inline constexpr int kPublisher = 161;          // test_publisher.cpp
inline constexpr int kPublisherNoServer = 162;  // test_publisher.cpp: a domain with no server
// tests/integration/test_soak_tool.cpp (occ4d-soak takes domains up to 200)
inline constexpr int kSoakTool = 196;
inline constexpr int kSoakFaults = 197;
inline constexpr int kSnoop = 173;
inline constexpr int kForge = 174;
inline constexpr int kCancelForge = 175;
inline constexpr int kReuse = 176;
inline constexpr int kManyProcesses = 177;
// tests/export_daemon
inline constexpr int kExportCli = 111;
inline constexpr int kRefuseStream = 112;
inline constexpr int kRender = 113;
inline constexpr int kDashboard = 114;
inline constexpr int kAutoExport = 115;
// tests/robustness
inline constexpr int kHostileFrames = 121;
inline constexpr int kFrameBurst = 122;
inline constexpr int kManySources = 123;
inline constexpr int kHostileRequests = 131;
inline constexpr int kClientIds = 132;
// tests/persist
inline constexpr int kPersistKill = 141;
inline constexpr int kPersistCorrupt = 142;
inline constexpr int kPersistFullDisk = 143;
// tests/replay
inline constexpr int kUnknownMask = 151;
inline constexpr int kReplayObserved = 152;
inline constexpr int kReplayOracle = 153;
inline constexpr int kReplayReal = 154;
inline constexpr int kReplayRealPresent = 155;
// tests/netns (inside network namespaces, but kept apart all the same)
inline constexpr int kNetnsLinkCut = 171;
inline constexpr int kNetnsStandby = 172;
// tests/security
inline constexpr int kSecurity = 181;
// ids given on a command line in CMake (not compiled in): listed so that nothing else takes them
inline constexpr int kPackageConsumer = 191;      // tests/package/CMakeLists.txt
inline constexpr int kPython = 192;               // tests/python/CMakeLists.txt (OCC4D_TEST_DOMAIN)
inline constexpr int kPythonNoServer = 195;       // tests/python/test_client.py: a domain with no server
inline constexpr int kPythonPip = 198;            // tests/python/CMakeLists.txt (python_pip_venv)
inline constexpr int kPythonCancel = 156;         // tests/python/test_cancel.py
inline constexpr int kPythonExportRender = 157;   // tests/python/test_export_render.py
inline constexpr int kPythonOptions = 158;        // tests/python/test_options.py
inline constexpr int kPythonBuiltinConfig = 160;  // tests/python/test_parity.py: no server on it
// tests/ros2, tests/export
inline constexpr int kRos2 = 193;
inline constexpr int kDashboardCounts = 194;
// issue 28 item 3: ROS 2 output that RViz2 and octomap users can consume (tests/ros2)
inline constexpr int kRos2LateReaders = 215;       // TF, issue stamps, late volatile readers, changed layers
inline constexpr int kRos2GridOctomap = 216;       // OccupancyGrid and Octomap against the server's answers
inline constexpr int kRos2Downsample = 217;        // ros2.voxel_stride
inline constexpr int kRos2GridOctomapWorld = 218;  // the same with ros2.frame=world
// tools/bench (occ4d-bench starts its own server)
inline constexpr int kBenchQuery = 211;
inline constexpr int kBenchPlan = 212;
inline constexpr int kBenchRawDds = 213;       // the query suite's raw Cyclone ping-pong (bench_raw_dds.hpp)
inline constexpr int kBenchPlanLearned = 214;  // the plan suite's second server (planner=learned)
inline constexpr int kBenchFirstFrame = 139;   // the fusion suite's fresh servers (bench_server.hpp)
inline constexpr int kBenchDdsperf =
    138;  // the query suite's Cyclone ddsperf ping and pong (bench_ddsperf.hpp)
// issue 30 hardening (tests/export_daemon, tests/persist, tests/client)
inline constexpr int kEmptyExport = 117;
inline constexpr int kClientOptions = 118;  // tests/client: no server on it
inline constexpr int kPersistFiles = 144;
// issue 30: time with several sources, bursts from many sources, restore checks
inline constexpr int kClockSources = 124;        // tests/robustness/test_time_sources.cpp
inline constexpr int kClockHandover = 125;       // tests/robustness/test_time_sources.cpp
inline constexpr int kManySourcesBurst = 126;    // tests/robustness/test_time_sources.cpp
inline constexpr int kPersistConfig = 127;       // tests/persist
inline constexpr int kPersistStamps = 128;       // tests/persist
inline constexpr int kPersistManySources = 129;  // tests/persist
inline constexpr int kServerParts = 199;         // tests/integration/test_server_parts.cpp
inline constexpr int kPublisherVerdicts = 200;   // tests/integration/test_publisher.cpp

// issue 30 failover (tests/integration/test_failover.cpp) and DDS Security with ROS 2 output
inline constexpr int kFailoverForgedActive = 205;
inline constexpr int kFailoverReplayedId = 206;
inline constexpr int kFailoverDuplicateId = 207;
inline constexpr int kFailoverFakeMembers = 208;
inline constexpr int kClientSecondReply = 209;
inline constexpr int kSecurityRos2 = 210;  // tests/security

inline constexpr int kOctomapToolsFreeSpace =
    163;  // tests/export_daemon: octomap-tools on the server's octrees
inline constexpr int kRelativeStreamedExport = 164;  // tests/export_daemon: relative names, streamed PLY
// issue 28 item 6: occ4d-scene's verdicts, a running server's /metrics, the dashboard's layers
inline constexpr int kSceneVerdicts = 201;       // tests/integration/test_scene_tool.cpp
inline constexpr int kServerMetrics = 202;       // tests/export/test_dashboard_counts.cpp
inline constexpr int kDashboardAllLayers = 203;  // tests/export/test_dashboard_counts.cpp

// issue 30 bounds under legal load (tests/robustness/test_session_bounds.cpp): 223-230
inline constexpr int kNeverReadingSessions = 223;
inline constexpr int kUnreadStreams = 224;
// issue 30 D4: the largest legal frames (tests/robustness/test_large_frames.cpp)
inline constexpr int kLargestLegalFrames = 219;
inline constexpr int kBeyondLargestSample = 220;
// issue 29: queries and fusion ahead of planning (tests/integration/test_server_threads.cpp,
// tools/bench/suite_plan.cpp's fine frames while 16 clients plan)
inline constexpr int kThreadPriorities = 225;
inline constexpr int kBenchFinePlanning = 228;
// tests/fuzz/test_fuzz_peer.cpp: mutation fuzzing over DDS, and the fuzzer noticing failures.
inline constexpr int kFuzzPeer = 221;
inline constexpr int kFuzzPeerReplay = 222;
inline constexpr int kFuzzPeerCrash = 226;
inline constexpr int kFuzzPeerHang = 227;

inline constexpr std::array kAll = {kParticipantLimit,
                                    kBadInput,
                                    kManyClients,
                                    kShutdown,
                                    kBadQuery,
                                    kPlanning,
                                    kCancel,
                                    kSampler,
                                    kShutdownBusy,
                                    kPlanPaths,
                                    kRestartInFlight,
                                    kPlanPathsLearned,
                                    kSoakTool,
                                    kSoakFaults,
                                    kSnoop,
                                    kForge,
                                    kCancelForge,
                                    kReuse,
                                    kManyProcesses,
                                    kExportCli,
                                    kRefuseStream,
                                    kRender,
                                    kDashboard,
                                    kAutoExport,
                                    kHostileFrames,
                                    kFrameBurst,
                                    kManySources,
                                    kHostileRequests,
                                    kClientIds,
                                    kPersistKill,
                                    kPersistCorrupt,
                                    kPersistFullDisk,
                                    kUnknownMask,
                                    kReplayObserved,
                                    kReplayOracle,
                                    kReplayReal,
                                    kReplayRealPresent,
                                    kNetnsLinkCut,
                                    kNetnsStandby,
                                    kSecurity,
                                    kPackageConsumer,
                                    kPython,
                                    kPythonNoServer,
                                    kRos2,
                                    kDashboardCounts,
                                    kRos2LateReaders,
                                    kRos2GridOctomap,
                                    kRos2Downsample,
                                    kRos2GridOctomapWorld,
                                    kBenchQuery,
                                    kBenchPlan,
                                    kBenchRawDds,
                                    kBenchDdsperf,
                                    kBenchFirstFrame,
                                    kBenchPlanLearned,
                                    kPublisher,
                                    kPublisherNoServer,
                                    kPythonPip,
                                    kPythonCancel,
                                    kPythonExportRender,
                                    kPythonOptions,
                                    kPythonBuiltinConfig,
                                    kEmptyExport,
                                    kClientOptions,
                                    kPersistFiles,
                                    kClockSources,
                                    kClockHandover,
                                    kManySourcesBurst,
                                    kPersistConfig,
                                    kPersistStamps,
                                    kPersistManySources,
                                    kServerParts,
                                    kPublisherVerdicts,
                                    kOctomapToolsFreeSpace,
                                    kRelativeStreamedExport,
                                    kSceneVerdicts,
                                    kServerMetrics,
                                    kDashboardAllLayers,
                                    kFailoverForgedActive,
                                    kFailoverReplayedId,
                                    kFailoverDuplicateId,
                                    kFailoverFakeMembers,
                                    kClientSecondReply,
                                    kSecurityRos2,
                                    kNeverReadingSessions,
                                    kUnreadStreams,
                                    kLargestLegalFrames,
                                    kBeyondLargestSample,
                                    kThreadPriorities,
                                    kBenchFinePlanning,
                                    kFuzzPeer,
                                    kFuzzPeerReplay,
                                    kFuzzPeerCrash,
                                    kFuzzPeerHang};

constexpr bool allDistinct() {
  for (std::size_t i = 0; i < kAll.size(); ++i)
    for (std::size_t j = i + 1; j < kAll.size(); ++j)
      if (kAll[i] == kAll[j]) return false;
  return true;
}
static_assert(allDistinct(), "two tests share a DDS domain id: give one a free id in test_domains.hpp");

}  // namespace occ4d::testing::domains
