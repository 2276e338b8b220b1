// Consumer of the installed occ4d package: publishes one forecast with one occupied voxel to a
// running occ4d-server, waits until it is fused, and queries that voxel and a free one.
// Usage: occ4d_consumer DOMAIN_ID. Exit 0 when the answers are right.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <occ4d/client/client.hpp>
#include <occ4d/client/publisher.hpp>
#include <thread>

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: occ4d_consumer DOMAIN_ID\n");
    return 2;
  }
  using namespace occ4d;
  client::Options options;
  options.domain_id = std::atoi(argv[1]);
  options.timeout = std::chrono::seconds(20);
  try {
    client::FramePublisher publisher(options);
    client::Client client(options);
    if (!publisher.waitForServer(std::chrono::seconds(20))) {
      std::fprintf(stderr, "no server matched the frame writer\n");
      return 1;
    }
    ForecastFrame frame;
    frame.source_id = "consumer";
    frame.stamp = 1.0;
    frame.grid.origin = {-4.f, -4.f, -2.f};
    frame.grid.voxel_size = {0.5f, 0.5f, 0.5f};
    frame.grid.dims = {16, 16, 8};
    ForecastStep step;
    VoxelReport v;
    v.index = frame.grid.linearIndex({10, 8, 4});  // centre (1.25, 0.25, 0.25)
    v.cls = 4;                                     // car
    v.probability = 0.95f;
    step.occupancy.voxels.push_back(v);
    frame.steps.push_back(step);
    publisher.publish(frame);

    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (client.status().frames_fused < 1) {
      if (std::chrono::steady_clock::now() > deadline) {
        std::fprintf(stderr, "frame was not fused within 30 s\n");
        return 1;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    const auto answers = client.occupancy({{1.25, 0.25, 0.25}, {-3.0, -3.0, -1.0}}, {0.0, true, false});
    std::printf("occupied voxel: %s p=%.2f class %d; free voxel: %s\n", client::stateName(answers[0].state),
                answers[0].probability, int(answers[0].cls), client::stateName(answers[1].state));
    const bool ok = answers.size() == 2 && answers[0].state == client::State::kOccupied &&
                    answers[0].cls == 4 && answers[1].state == client::State::kFree;
    return ok ? 0 : 1;
  } catch (const client::Error& e) {
    std::fprintf(stderr, "occ4d error: %s\n", e.what());
    return 1;
  }
}
