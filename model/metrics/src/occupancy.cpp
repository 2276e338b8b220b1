#include "occ4d/metrics/occupancy.hpp"

#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "occ4d/model/classes.hpp"

namespace occ4d::metrics {

ConfusionMatrix::ConfusionMatrix(int num_classes)
    : n_(num_classes), counts_(size_t(num_classes) * size_t(num_classes), 0) {
  if (num_classes < 2) throw std::invalid_argument("a confusion matrix needs at least 2 classes");
}

ConfusionMatrix& ConfusionMatrix::operator+=(const ConfusionMatrix& o) {
  if (o.n_ != n_) throw std::invalid_argument("adding confusion matrices of different sizes");
  for (size_t i = 0; i < counts_.size(); ++i) counts_[i] += o.counts_[i];
  return *this;
}

uint64_t ConfusionMatrix::total() const {
  uint64_t s = 0;
  for (uint64_t c : counts_) s += c;
  return s;
}

double ConfusionMatrix::iou(int cls) const {
  uint64_t row = 0, col = 0;
  for (int k = 0; k < n_; ++k) {
    row += at(cls, k);
    col += at(k, cls);
  }
  const uint64_t tp = at(cls, cls);
  const uint64_t uni = row + col - tp;  // TP + FN + FP
  if (uni == 0) return std::numeric_limits<double>::quiet_NaN();
  return double(tp) / double(uni);
}

double ConfusionMatrix::meanIoU() const {
  double sum = 0.0;
  int used = 0;
  for (int c = 1; c < n_; ++c) {
    const double v = iou(c);
    if (std::isnan(v)) continue;
    sum += v;
    ++used;
  }
  return used ? sum / used : std::numeric_limits<double>::quiet_NaN();
}

ConfusionMatrix ConfusionMatrix::remapped(const std::vector<int>& mapping, int num_out) const {
  if (int(mapping.size()) != n_) throw std::invalid_argument("class mapping has the wrong size");
  ConfusionMatrix out(num_out);
  for (int g = 0; g < n_; ++g)
    for (int p = 0; p < n_; ++p)
      if (at(g, p)) out.add(mapping[size_t(g)], mapping[size_t(p)], at(g, p));
  return out;
}

Status accumulateFrame(ConfusionMatrix& cm, const SparseLabels& gt, const SparseLabels& pred,
                       int64_t num_voxels) {
  const int n = cm.numClasses();
  auto fail = [](std::string m) { return Status::error(std::move(m)); };
  // A merge of the two sorted lists: each index listed in either gets one count.
  ConfusionMatrix frame(n);
  uint64_t listed = 0;
  size_t i = 0, j = 0;
  uint32_t last = 0;
  bool have_last = false;
  while (i < gt.size() || j < pred.size()) {
    uint32_t idx;
    int g = 0, p = 0;
    if (j >= pred.size() || (i < gt.size() && gt[i].index < pred[j].index)) {
      idx = gt[i].index;
      g = gt[i++].label;
    } else if (i >= gt.size() || pred[j].index < gt[i].index) {
      idx = pred[j].index;
      p = pred[j++].label;
    } else {
      idx = gt[i].index;
      g = gt[i++].label;
      p = pred[j++].label;
    }
    if (have_last && idx <= last) {
      std::ostringstream m;
      m << "voxel lists must be sorted by index without duplicates (index " << idx << ")";
      return fail(m.str());
    }
    if (int64_t(idx) >= num_voxels) {
      std::ostringstream m;
      m << "voxel index " << idx << " is outside the grid (" << num_voxels << " voxels)";
      return fail(m.str());
    }
    if (g >= n || p >= n) {
      std::ostringstream m;
      m << "label " << std::max(g, p) << " is outside 0.." << n - 1;
      return fail(m.str());
    }
    last = idx;
    have_last = true;
    frame.add(g, p);
    ++listed;
  }
  frame.add(0, 0, uint64_t(num_voxels) - listed);
  cm += frame;
  return Status::success();
}

std::vector<int> gmoGsoMapping() {
  std::vector<int> m(kNumClasses, 0);
  for (int c = 1; c < kNumClasses; ++c) m[size_t(c)] = isMovableClass(c) ? 1 : 2;
  return m;
}

std::vector<int> gmoBinaryMapping() {
  std::vector<int> m(kNumClasses, 0);
  for (int c = 1; c < kNumClasses; ++c) m[size_t(c)] = isMovableClass(c) ? 1 : 0;
  return m;
}

ForecastConfusion::ForecastConfusion(int num_classes, int num_steps)
    : steps_(size_t(num_steps), ConfusionMatrix(num_classes)) {}

Status ForecastConfusion::add(int step, const SparseLabels& gt, const SparseLabels& pred,
                              int64_t num_voxels) {
  if (step < 0 || step >= numSteps())
    return Status::error("forecast step " + std::to_string(step) + " is out of range");
  return accumulateFrame(steps_[size_t(step)], gt, pred, num_voxels);
}

ConfusionMatrix ForecastConfusion::pooledFuture(int last) const {
  ConfusionMatrix out(numClasses());
  for (int j = 1; j <= last && j < numSteps(); ++j) out += steps_[size_t(j)];
  return out;
}

ForecastConfusion ForecastConfusion::remapped(const std::vector<int>& mapping, int num_out) const {
  ForecastConfusion out(num_out, numSteps());
  for (int j = 0; j < numSteps(); ++j) out.steps_[size_t(j)] = steps_[size_t(j)].remapped(mapping, num_out);
  return out;
}

ForecastConfusion& ForecastConfusion::operator+=(const ForecastConfusion& o) {
  if (o.numSteps() != numSteps()) throw std::invalid_argument("adding forecasts of different lengths");
  for (int j = 0; j < numSteps(); ++j) steps_[size_t(j)] += o.steps_[size_t(j)];
  return *this;
}

namespace {
// nanmean: a class absent at every step of the average contributes nothing.
double meanSkippingNaN(const std::vector<double>& v) {
  double s = 0.0;
  int n = 0;
  for (double x : v)
    if (!std::isnan(x)) {
      s += x;
      ++n;
    }
  return n ? s / n : std::numeric_limits<double>::quiet_NaN();
}
}  // namespace

OccupancyScores scoreForecast(const ForecastConfusion& fc, int future_steps) {
  if (future_steps < 1 || future_steps >= fc.numSteps())
    throw std::invalid_argument("future_steps must be in 1..f");
  const int n = fc.numClasses();
  OccupancyScores s;
  const ConfusionMatrix& present = fc.step(0);
  const ConfusionMatrix future = fc.pooledFuture(future_steps);
  s.iou_present.resize(size_t(n));
  s.iou_future.resize(size_t(n));
  s.iou_weighted.resize(size_t(n));
  for (int c = 0; c < n; ++c) {
    s.iou_present[size_t(c)] = present.iou(c);
    s.iou_future[size_t(c)] = future.iou(c);
    // Eq. 3: mean over t of the mean IoU over steps 1..t.
    std::vector<double> outer;
    for (int t = 1; t <= future_steps; ++t) {
      std::vector<double> inner;
      for (int k = 1; k <= t; ++k) inner.push_back(fc.step(k).iou(c));
      outer.push_back(meanSkippingNaN(inner));
    }
    s.iou_weighted[size_t(c)] = meanSkippingNaN(outer);
  }
  auto meanOverClasses = [n](const std::vector<double>& v) {
    return meanSkippingNaN(std::vector<double>(v.begin() + 1, v.begin() + n));
  };
  s.miou_present = meanOverClasses(s.iou_present);
  s.miou_future = meanOverClasses(s.iou_future);
  s.miou_future_weighted = meanOverClasses(s.iou_weighted);
  for (int j = 0; j <= future_steps; ++j) s.miou_per_step.push_back(fc.step(j).meanIoU());
  return s;
}

}  // namespace occ4d::metrics
