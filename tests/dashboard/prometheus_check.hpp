#pragma once
// A strict reader of the Prometheus text exposition format 0.0.4
// (prometheus.io/docs/instrumenting/exposition_formats): every line is a comment, a HELP/TYPE
// line or a sample; metric and label names match the spec's patterns; label values are quoted
// with \\ \" \n escapes; values are Go floats (incl. NaN, +Inf, -Inf); each family has at most one
// TYPE, given before its samples; summary samples are the family name with a quantile label, or
// _sum / _count. Returns the samples keyed as `name{label="value",...}` or an error.

#include <cmath>
#include <cstdlib>
#include <map>
#include <optional>
#include <regex>
#include <set>
#include <sstream>
#include <string>

namespace occ4d::testing {

struct PromParse {
  std::map<std::string, double> samples;
  std::map<std::string, std::string> types;
  std::string error;  // empty = valid
};

inline PromParse parsePrometheus(const std::string& text) {
  PromParse out;
  const std::regex name_re("[a-zA-Z_:][a-zA-Z0-9_:]*");
  const std::regex label_name_re("[a-zA-Z_][a-zA-Z0-9_]*");
  std::set<std::string> sampled_families;
  std::istringstream in(text);
  std::string line;
  int n = 0;
  auto fail = [&](const std::string& why) {
    out.error = "line " + std::to_string(n) + ": " + why + ": '" + line + "'";
    return out;
  };
  if (!text.empty() && text.back() != '\n') {
    out.error = "text must end with a line feed";
    return out;
  }
  while (std::getline(in, line)) {
    ++n;
    if (line.empty()) continue;
    if (line[0] == '#') {
      std::istringstream ls(line.substr(1));
      std::string kw, name, rest;
      ls >> kw >> name;
      if (kw != "HELP" && kw != "TYPE") continue;  // plain comment
      if (!std::regex_match(name, name_re)) return fail("bad metric name in " + kw);
      std::getline(ls, rest);
      if (kw == "TYPE") {
        const std::string t = rest.empty() ? "" : rest.substr(1);
        if (t != "counter" && t != "gauge" && t != "summary" && t != "histogram" && t != "untyped")
          return fail("unknown type '" + t + "'");
        if (out.types.count(name)) return fail("second TYPE for " + name);
        if (sampled_families.count(name)) return fail("TYPE after samples of " + name);
        out.types[name] = t;
      }
      continue;
    }
    // sample: name [{labels}] value [timestamp]
    size_t i = 0;
    while (i < line.size() && line[i] != '{' && line[i] != ' ') ++i;
    const std::string name = line.substr(0, i);
    if (!std::regex_match(name, name_re)) return fail("bad metric name");
    std::string key = name;
    std::map<std::string, std::string> labels;
    if (i < line.size() && line[i] == '{') {
      ++i;
      key += "{";
      bool first = true;
      while (true) {
        if (i >= line.size()) return fail("unterminated labels");
        if (line[i] == '}') {
          ++i;
          break;
        }
        if (!first) {
          if (line[i] != ',') return fail("expected ',' between labels");
          ++i;
          if (i < line.size() && line[i] == '}') {
            ++i;
            break;
          }  // trailing comma is allowed
        }
        size_t j = i;
        while (j < line.size() && line[j] != '=') ++j;
        const std::string lname = line.substr(i, j - i);
        if (!std::regex_match(lname, label_name_re)) return fail("bad label name '" + lname + "'");
        if (j + 1 >= line.size() || line[j + 1] != '"') return fail("label value must be quoted");
        std::string value;
        size_t k = j + 2;
        for (; k < line.size() && line[k] != '"'; ++k) {
          if (line[k] == '\\') {
            if (++k >= line.size()) return fail("dangling escape");
            if (line[k] == 'n')
              value += '\n';
            else if (line[k] == '\\' || line[k] == '"')
              value += line[k];
            else
              return fail("bad escape");
          } else {
            value += line[k];
          }
        }
        if (k >= line.size()) return fail("unterminated label value");
        if (labels.count(lname)) return fail("duplicate label " + lname);
        labels[lname] = value;
        key += (first ? "" : ",") + lname + "=\"" + value + "\"";
        first = false;
        i = k + 1;
      }
      key += "}";
    }
    if (i >= line.size() || line[i] != ' ') return fail("expected a space before the value");
    std::istringstream vs(line.substr(i + 1));
    std::string value, ts, extra;
    vs >> value >> ts >> extra;
    if (!extra.empty()) return fail("trailing text");
    double v = 0;
    if (value == "NaN")
      v = std::nan("");
    else if (value == "+Inf")
      v = INFINITY;
    else if (value == "-Inf")
      v = -INFINITY;
    else {
      char* end = nullptr;
      v = std::strtod(value.c_str(), &end);
      if (value.empty() || *end) return fail("bad value '" + value + "'");
    }
    if (!ts.empty() && ts.find_first_not_of("-0123456789") != std::string::npos) return fail("bad timestamp");
    // Which family does it belong to?
    std::string family = name;
    for (const char* suffix : {"_sum", "_count", "_bucket"}) {
      const std::string s = suffix;
      if (name.size() > s.size() && name.compare(name.size() - s.size(), s.size(), s) == 0) {
        const std::string base = name.substr(0, name.size() - s.size());
        if (out.types.count(base) && (out.types[base] == "summary" || out.types[base] == "histogram"))
          family = base;
      }
    }
    const auto type = out.types.find(family);
    if (type != out.types.end()) {
      if (type->second == "counter" && !(v >= 0)) return fail("counter must be >= 0");
      if (type->second == "summary" && family == name && !labels.count("quantile"))
        return fail("summary sample without quantile label");
    }
    sampled_families.insert(family);
    if (out.samples.count(key)) return fail("duplicate sample " + key);
    out.samples[key] = v;
  }
  return out;
}

}  // namespace occ4d::testing
