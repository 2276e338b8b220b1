// occ4d-learned-planner-dump FEATURES.npy SCORES.npy [MODEL.onnx]: the learned planner's scores
// of feature rows (N x LearnedScorerLayout::kFeatures, float32; e.g. occ4d-plan-data's
// `features`, flattened), by the built-in model or the given ONNX file, as float32 (N,). The
// Python side (test_learned_planner.py) compares them with PyTorch on the same rows.

#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include "occ4d/planner/learned_scorer.hpp"
#include "occ4d/sim/npy.hpp"

using namespace occ4d;

int main(int argc, char** argv) {
  if (argc != 3 && argc != 4) {
    std::fprintf(stderr, "usage: %s FEATURES.npy SCORES.npy [MODEL.onnx]\n", argv[0]);
    return 2;
  }
  using L = planner::LearnedScorerLayout;
  const StatusOr<sim::npy::Array> in = sim::npy::readNpy(argv[1]);
  if (!in.ok() || in->descr != "<f4" || in->size() % size_t(L::kFeatures) != 0) {
    std::fprintf(stderr, "%s: need float32 rows of %d values\n", argv[1], L::kFeatures);
    return 2;
  }
  StatusOr<std::shared_ptr<const planner::LearnedScorer>> scorer = planner::LearnedScorer::builtin();
  if (argc == 4) {
    std::ifstream f(argv[3], std::ios::binary);
    std::ostringstream bytes;
    bytes << f.rdbuf();
    scorer = planner::LearnedScorer::create(bytes.str());
  }
  if (!scorer.ok()) {
    std::fprintf(stderr, "model: %s\n", scorer.status().message.c_str());
    return 2;
  }
  std::vector<float> rows(in->size());
  std::memcpy(rows.data(), in->data.data(), rows.size() * sizeof(float));
  const StatusOr<std::vector<float>> scores = (*scorer)->score(rows);
  if (!scores.ok()) {
    std::fprintf(stderr, "score: %s\n", scores.status().message.c_str());
    return 1;
  }
  std::ofstream out(argv[2], std::ios::binary);
  out << sim::npy::toNpy(*scores, {scores->size()});
  return out ? 0 : 1;
}
