# server/: the daemon.
#   config/     ServerConfig: YAML / --set keys, defaults, checks (no DDS)        -> occ4d_server_config
#   core/       time-layered OctoMap store, fusion, query engine (model/core, OctoMap, TBB only) -> occ4d_server_core
#   daemon/     DDS endpoints and main()                                             -> occ4d-server
#   export/     PCL / OctoMap export and OpenCV renders                              -> occ4d_export
#   dashboard/  HTTP dashboard and Prometheus metrics                                -> occ4d_dashboard
occ4d_add_subdirectories(config core daemon dashboard export persist ros2)
