// A small JSON reader for the host tests (objects, arrays, strings, numbers, booleans, null).
#ifndef SMAROD_HOST_JSON_H
#define SMAROD_HOST_JSON_H

#include <map>
#include <memory>
#include <string>
#include <vector>

struct Json {
    enum Kind { Null, Bool, Number, String, Array, Object } kind = Null;
    bool b = false;
    double num = 0;
    std::string str;
    std::vector<Json> arr;
    std::map<std::string, Json> obj;

    bool is_null() const { return kind == Null; }
    bool has(const std::string &k) const { return kind == Object && obj.count(k) != 0; }
    const Json &operator[](const std::string &k) const;
    const Json &operator[](size_t i) const { return arr.at(i); }
    long long as_int() const { return static_cast<long long>(num); }
};

// Parses `text`; on a syntax error sets `error` and returns a Null value.
Json json_parse(const std::string &text, std::string &error);

#endif
