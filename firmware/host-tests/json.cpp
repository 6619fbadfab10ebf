#include "json.h"

#include <cstdlib>

namespace {

struct Parser {
    const std::string &s;
    size_t i;
    std::string err;

    explicit Parser(const std::string &text) : s(text), i(0) {}

    void ws() {
        while (i < s.size() && (s[i] == ' ' || s[i] == '\n' || s[i] == '\r' || s[i] == '\t')) {
            ++i;
        }
    }
    bool fail(const char *what) {
        if (err.empty()) {
            err = std::string(what) + " at offset " + std::to_string(i);
        }
        return false;
    }
    bool lit(const char *w) {
        size_t n = std::string(w).size();
        if (s.compare(i, n, w) != 0) {
            return fail("bad literal");
        }
        i += n;
        return true;
    }
    bool string(std::string &out) {
        if (s[i] != '"') {
            return fail("expected string");
        }
        ++i;
        while (i < s.size() && s[i] != '"') {
            if (s[i] == '\\') {
                ++i;
                if (i >= s.size()) {
                    return fail("bad escape");
                }
                char c = s[i];
                out.push_back(c == 'n' ? '\n' : c == 't' ? '\t' : c);
            } else {
                out.push_back(s[i]);
            }
            ++i;
        }
        if (i >= s.size()) {
            return fail("unterminated string");
        }
        ++i;
        return true;
    }
    bool value(Json &v) {
        ws();
        if (i >= s.size()) {
            return fail("unexpected end");
        }
        char c = s[i];
        if (c == '{') {
            v.kind = Json::Object;
            ++i;
            ws();
            if (s[i] == '}') {
                ++i;
                return true;
            }
            for (;;) {
                ws();
                std::string k;
                if (!string(k)) {
                    return false;
                }
                ws();
                if (s[i] != ':') {
                    return fail("expected ':'");
                }
                ++i;
                if (!value(v.obj[k])) {
                    return false;
                }
                ws();
                if (s[i] == ',') {
                    ++i;
                } else if (s[i] == '}') {
                    ++i;
                    return true;
                } else {
                    return fail("expected ',' or '}'");
                }
            }
        }
        if (c == '[') {
            v.kind = Json::Array;
            ++i;
            ws();
            if (s[i] == ']') {
                ++i;
                return true;
            }
            for (;;) {
                v.arr.push_back(Json());
                if (!value(v.arr.back())) {
                    return false;
                }
                ws();
                if (s[i] == ',') {
                    ++i;
                } else if (s[i] == ']') {
                    ++i;
                    return true;
                } else {
                    return fail("expected ',' or ']'");
                }
            }
        }
        if (c == '"') {
            v.kind = Json::String;
            return string(v.str);
        }
        if (c == 't') {
            v.kind = Json::Bool;
            v.b = true;
            return lit("true");
        }
        if (c == 'f') {
            v.kind = Json::Bool;
            return lit("false");
        }
        if (c == 'n') {
            return lit("null");
        }
        const char *start = s.c_str() + i;
        char *end = nullptr;
        v.num = std::strtod(start, &end);
        if (end == start) {
            return fail("bad value");
        }
        v.kind = Json::Number;
        i += static_cast<size_t>(end - start);
        return true;
    }
};

const Json kNull;

}  // namespace

const Json &Json::operator[](const std::string &k) const {
    auto it = obj.find(k);
    return it == obj.end() ? kNull : it->second;
}

Json json_parse(const std::string &text, std::string &error) {
    Parser p(text);
    Json v;
    if (!p.value(v)) {
        error = p.err;
        return Json();
    }
    return v;
}
