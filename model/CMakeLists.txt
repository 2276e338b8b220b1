# model/: the pure domain core. No DDS, no files. Each component is its own library:
#   core/      grid, classes, frames, validation, fusion rule   -> occ4d::model_core
#   metrics/   mIoU, VPQ, planning L2 / collision             -> occ4d::metrics
#   forecast/  action-conditioned forecasters                  -> occ4d::forecast
#   planner/   trajectory sampler and occupancy costs          -> occ4d::planner
occ4d_add_subdirectories(core metrics forecast planner)
