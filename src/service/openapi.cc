#include "service/openapi.h"

#include <nlohmann/json.hpp>

#include "gaintune/core/version.h"

namespace gaintune::service {
namespace {

// Paths and schemas; "info.version" is filled in from the build.
constexpr const char* kDocument = R"json({
  "openapi": "3.0.3",
  "info": {"title": "gaintune tuning service", "version": "",
           "description": "Submit simulate, tune, bench and export jobs of gaintune problem files; follow their events; fetch results and artifacts. Errors are JSON {\"error\", \"path\"?}."},
  "components": {
    "securitySchemes": {"bearer": {"type": "http", "scheme": "bearer"}},
    "schemas": {
      "Error": {"type": "object", "required": ["error"],
                "properties": {"error": {"type": "string"}, "path": {"type": "string", "description": "JSON path of the offending value"}}},
      "JobRequest": {"type": "object", "additionalProperties": false,
        "description": "problem is required, except for an export with from_job",
        "properties": {
          "problem": {"description": "a problem file's content (object) or its text (string)", "oneOf": [{"type": "object"}, {"type": "string"}]},
          "problem_file": {"type": "string", "description": "recorded as the result's problem.file"},
          "command": {"type": "string", "enum": ["simulate", "tune", "bench", "export"], "default": "tune"},
          "designs": {"type": "array", "items": {"type": "string"}},
          "from_job": {"type": "string", "description": "export only: the succeeded tune or simulate job whose problem and design gain (options.design) are exported"},
          "options": {"type": "object", "description": "bench: methods, seeds, budget, start, micro, micro_repetitions; export: design, target, sample_time_s, observer, measure, observer_speed, fixed_point, scenario, prefix, max_vector_samples, strict, K"}}},
      "JobCreated": {"type": "object", "properties": {"id": {"type": "string"}, "status": {"type": "string"}, "url": {"type": "string"}}},
      "DesignProgress": {"type": "object", "properties": {"name": {"type": "string"}, "evaluations": {"type": "integer"},
        "budget": {"type": "integer"}, "best_objective": {"type": "number", "nullable": true}, "feasible": {"type": "boolean"}}},
      "Job": {"type": "object",
        "properties": {"id": {"type": "string"},
          "status": {"type": "string", "enum": ["queued", "running", "succeeded", "failed", "cancelled"]},
          "command": {"type": "string"}, "problem_name": {"type": "string"},
          "created_at": {"type": "string", "format": "date-time"},
          "started_at": {"type": "string", "format": "date-time", "nullable": true},
          "finished_at": {"type": "string", "format": "date-time", "nullable": true},
          "attempts": {"type": "integer"}, "url": {"type": "string"}, "result_url": {"type": "string"},
          "document_name": {"type": "string"},
          "progress": {"type": "object", "properties": {"designs": {"type": "array", "items": {"$ref": "#/components/schemas/DesignProgress"}}}},
          "error": {"type": "string"}}},
      "JobList": {"type": "object", "properties": {"jobs": {"type": "array", "items": {"$ref": "#/components/schemas/Job"}},
                                                   "next_after": {"type": "string", "nullable": true}}},
      "Event": {"type": "object", "required": ["sequence", "kind"],
        "properties": {"sequence": {"type": "integer"},
          "kind": {"type": "string", "enum": ["job_queued", "job_started", "design_started", "tuner_progress", "design_finished",
                   "artifacts_written", "job_finished", "job_failed", "checkpoint_saved", "job_requeued", "job_resumed"]},
          "time_s": {"type": "number"}, "design": {"type": "string"}, "evaluations": {"type": "integer"},
          "budget": {"type": "integer"}, "best_objective": {"type": "number", "nullable": true},
          "feasible": {"type": "boolean"}, "artifacts": {"type": "array", "items": {"type": "string"}},
          "status": {"type": "string"}, "message": {"type": "string"}}},
      "Events": {"type": "object", "properties": {"id": {"type": "string"}, "status": {"type": "string"},
        "events": {"type": "array", "items": {"$ref": "#/components/schemas/Event"}}, "last_sequence": {"type": "integer"}}},
      "Artifacts": {"type": "object", "properties": {"id": {"type": "string"}, "artifacts": {"type": "array", "items": {"type": "object",
        "properties": {"path": {"type": "string"}, "size": {"type": "integer"}, "content_type": {"type": "string"}, "url": {"type": "string"}}}}}}
    },
    "parameters": {
      "id": {"name": "id", "in": "path", "required": true, "schema": {"type": "string"}}
    },
    "responses": {
      "Error": {"description": "an error", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}}
    }
  },
  "security": [{"bearer": []}],
  "paths": {
    "/healthz": {"get": {"summary": "liveness (no token needed)", "security": [],
      "responses": {"200": {"description": "serving", "content": {"application/json": {"schema": {"type": "object"}}}}}}},
    "/metrics": {"get": {"summary": "Prometheus text: jobs by status, queue length, evaluations per second, request latency histogram",
      "responses": {"200": {"description": "metrics", "content": {"text/plain": {"schema": {"type": "string"}}}},
                    "401": {"$ref": "#/components/responses/Error"}}}},
    "/api/v1/openapi.json": {"get": {"summary": "this document", "security": [],
      "responses": {"200": {"description": "OpenAPI 3 document", "content": {"application/json": {"schema": {"type": "object"}}}}}}},
    "/api/v1/jobs": {
      "post": {"summary": "submit a job",
        "parameters": [{"name": "Idempotency-Key", "in": "header", "schema": {"type": "string"},
                        "description": "a retried POST with the same key returns the first job (200)"}],
        "requestBody": {"required": true, "content": {"application/json": {"schema": {"$ref": "#/components/schemas/JobRequest"}}}},
        "responses": {"201": {"description": "queued", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/JobCreated"}}}},
                      "200": {"description": "the job first made with this Idempotency-Key", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/JobCreated"}}}},
                      "400": {"$ref": "#/components/responses/Error"}, "401": {"$ref": "#/components/responses/Error"},
                      "413": {"$ref": "#/components/responses/Error"}}},
      "get": {"summary": "jobs, newest first, paged",
        "parameters": [{"name": "status", "in": "query", "schema": {"type": "string", "enum": ["queued", "running", "succeeded", "failed", "cancelled"]}},
                       {"name": "limit", "in": "query", "schema": {"type": "integer", "minimum": 1, "maximum": 500, "default": 50}},
                       {"name": "after", "in": "query", "schema": {"type": "string"}, "description": "a job id: the jobs older than it"}],
        "responses": {"200": {"description": "jobs", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/JobList"}}}},
                      "400": {"$ref": "#/components/responses/Error"}}}},
    "/api/v1/jobs/{id}": {
      "parameters": [{"$ref": "#/components/parameters/id"}],
      "get": {"summary": "a job's status and progress",
        "responses": {"200": {"description": "the job", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Job"}}}},
                      "404": {"$ref": "#/components/responses/Error"}}},
      "delete": {"summary": "remove a finished job and its artifacts",
        "responses": {"200": {"description": "deleted", "content": {"application/json": {"schema": {"type": "object"}}}},
                      "404": {"$ref": "#/components/responses/Error"}, "409": {"$ref": "#/components/responses/Error"}}}},
    "/api/v1/jobs/{id}/events": {
      "parameters": [{"$ref": "#/components/parameters/id"},
                     {"name": "after", "in": "query", "schema": {"type": "integer", "minimum": 0, "default": 0}},
                     {"name": "wait_s", "in": "query", "schema": {"type": "number", "minimum": 0, "default": 0},
                      "description": "long poll: wait up to this long (capped by the server) when no event is there yet"}],
      "get": {"summary": "the job's events after sequence number `after`",
        "responses": {"200": {"description": "events", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Events"}}}},
                      "404": {"$ref": "#/components/responses/Error"}}}},
    "/api/v1/jobs/{id}/result": {
      "parameters": [{"$ref": "#/components/parameters/id"}],
      "get": {"summary": "result.json, simulation.json, bench.json or <prefix>.json, as the CLI writes it",
        "responses": {"200": {"description": "the result document", "content": {"application/json": {"schema": {"type": "object"}}}},
                      "404": {"$ref": "#/components/responses/Error"}, "409": {"$ref": "#/components/responses/Error"}}}},
    "/api/v1/jobs/{id}/artifacts": {
      "parameters": [{"$ref": "#/components/parameters/id"}],
      "get": {"summary": "the job's files",
        "responses": {"200": {"description": "list", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Artifacts"}}}},
                      "404": {"$ref": "#/components/responses/Error"}}}},
    "/api/v1/jobs/{id}/artifacts/{path}": {
      "parameters": [{"$ref": "#/components/parameters/id"},
                     {"name": "path", "in": "path", "required": true, "schema": {"type": "string"},
                      "description": "relative path of the file, '/' separated (csv/lqr__road_step.csv)"}],
      "get": {"summary": "one file (plots, CSV, firmware) with its content type; a path that leaves the job's folder is 404",
        "responses": {"200": {"description": "the file", "content": {"application/octet-stream": {"schema": {"type": "string", "format": "binary"}}}},
                      "404": {"$ref": "#/components/responses/Error"}}}},
    "/api/v1/jobs/{id}/cancel": {
      "parameters": [{"$ref": "#/components/parameters/id"}],
      "post": {"summary": "cancel a queued or running job",
        "responses": {"202": {"description": "cancelling", "content": {"application/json": {"schema": {"type": "object"}}}},
                      "404": {"$ref": "#/components/responses/Error"}, "409": {"$ref": "#/components/responses/Error"}}}}
  }
})json";

}  // namespace

const std::string& OpenApiDocument() {
  static const std::string doc = []() {
    auto j = nlohmann::json::parse(kDocument);
    j["info"]["version"] = Version();
    return j.dump(2);
  }();
  return doc;
}

}  // namespace gaintune::service
