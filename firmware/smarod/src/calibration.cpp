#include "calibration.h"

#include "crc16.h"

namespace smarod {

static const uint8_t kMagic0 = 'S';
static const uint8_t kMagic1 = 'C';
static const uint8_t kLayout = 1;

void calibration_image(const Calibration cal[3], uint8_t set_mask, uint8_t out[kCalImageLen]) {
    out[0] = kMagic0;
    out[1] = kMagic1;
    out[2] = kLayout;
    out[3] = set_mask;
    for (uint8_t i = 0; i < 3; ++i) {
        put_u32(out + 4 + 8 * i, static_cast<uint32_t>(cal[i].offset_counts));
        put_f32(out + 8 + 8 * i, cal[i].scale_un_per_count);
    }
    put_u16(out + 28, crc16(out, 28));
}

bool calibration_parse(const uint8_t in[kCalImageLen], Calibration cal[3], uint8_t *set_mask) {
    if (in[0] != kMagic0 || in[1] != kMagic1 || in[2] != kLayout || in[3] > 7) {
        return false;
    }
    if (crc16(in, 28) != get_u16(in + 28)) {
        return false;
    }
    Calibration tmp[3];
    for (uint8_t i = 0; i < 3; ++i) {
        tmp[i].offset_counts = static_cast<int32_t>(get_u32(in + 4 + 8 * i));
        tmp[i].scale_un_per_count = get_f32(in + 8 + 8 * i);
        if (!calibration_scale_valid(tmp[i].scale_un_per_count)) {
            return false;
        }
    }
    for (uint8_t i = 0; i < 3; ++i) {
        cal[i] = tmp[i];
    }
    *set_mask = in[3];
    return true;
}

void calibration_defaults(Calibration cal[3]) {
    for (uint8_t i = 0; i < 3; ++i) {
        cal[i].offset_counts = 0;
        cal[i].scale_un_per_count = kDefaultScaleUnPerCount;
    }
}

bool calibration_scale_valid(float scale) {
    // NaN fails every comparison, infinities fail the bound.
    return (scale > 0.0f || scale < 0.0f) && scale <= 1.0e6f && scale >= -1.0e6f;
}

}  // namespace smarod
