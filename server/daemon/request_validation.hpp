#pragma once
// Request decoding and validation of every occ4d-server endpoint, as plain functions without DDS
// calls: a decode* function reads a DDS request sample (the generated C struct; no DDS runtime is
// touched), checks sizes BEFORE copying anything out of it, copies what the job needs into a
// plain struct and validates it. Each returns a RequestVerdict: ok, or the reason the request is
// refused (sent back to the client in the reply's error). Unit tests and libFuzzer targets call
// these directly (tests/robustness, fuzz/); the endpoints call exactly these, so what is tested
// is what the server does. Names here are kept stable for the fuzz targets.

#include "occ4d_export.h"
#include "occ4d_plan.h"
#include "occ4d_query.h"
#include "requests.hpp"

namespace occ4d::server {

// Each reads one DDS request sample into its plain struct (requests.hpp) and validates it.
RequestVerdict decodeIdentity(const occ4d_msgs_RequestHeader& header, RequestIdentity* out);
RequestVerdict decodeOccupancy(const occ4d_msgs_OccupancyRequest& req, const RequestLimits& limits,
                               OccupancyQuery* out);
RequestVerdict decodeBox(const occ4d_msgs_BoxRequest& req, const RequestLimits& limits, BoxQuery* out);
RequestVerdict decodeFlow(const occ4d_msgs_FlowRequest& req, const RequestLimits& limits, FlowQuery* out);
RequestVerdict decodePlan(const occ4d_msgs_PlanRequest& req, const RequestLimits& limits, PlanQuery* out);
RequestVerdict decodeCheck(const occ4d_msgs_CheckRequest& req, const RequestLimits& limits, CheckQuery* out);
RequestVerdict decodeRollout(const occ4d_msgs_RolloutRequest& req, const RequestLimits& limits,
                             RolloutQuery* out);
RequestVerdict decodeCancel(const occ4d_msgs_CancelRequest& req, CancelQuery* out);
RequestVerdict decodeExport(const occ4d_msgs_ExportRequest& req, const RequestLimits& limits,
                            ExportQuery* out);
RequestVerdict decodeRender(const occ4d_msgs_RenderRequest& req, const RequestLimits& limits,
                            RenderQuery* out);

}  // namespace occ4d::server
