// The calibration image kept in EEPROM: magic "SC", layout version, a mask of the channels
// the host has set, three (offset i32, scale f32) pairs, CRC-16/CCITT-FALSE of all that.
#ifndef SMAROD_CALIBRATION_H
#define SMAROD_CALIBRATION_H

#include <stdint.h>

#include "messages.h"

namespace smarod {

static const uint8_t kCalImageLen = 30;
static const uint16_t kCalEepromAddr = 0;
static const float kDefaultScaleUnPerCount = 1.0f;

// Writes the image of `cal` (3 channels) with `set_mask` into `out` (kCalImageLen bytes).
void calibration_image(const Calibration cal[3], uint8_t set_mask, uint8_t out[kCalImageLen]);
// Reads an image; returns false (and leaves `cal` alone) if the magic, version or CRC is wrong.
bool calibration_parse(const uint8_t in[kCalImageLen], Calibration cal[3], uint8_t *set_mask);
void calibration_defaults(Calibration cal[3]);
// A scale the firmware accepts: finite, non-zero, |scale| <= 1e6 uN per count.
bool calibration_scale_valid(float scale);

}  // namespace smarod

#endif
