// board.h -- pin map and hardware constants of the CLOVER demonstrator's MCU board
// (Arduino Nano / Pro Mini class, ATmega328P at 16 MHz). docs/firmware.md has the wiring table.
#pragma once
#include <stdint.h>

// UART0 (D0 RX, D1 TX) -> HC-05 SPP module at 115200 8N1.
#define CLOVER_BAUD 115200UL

// BNO055 on TWI (A4 SDA, A5 SCL), ADR pin low.
#define BNO055_ADDR 0x28
#define TWI_CLOCK_HZ 400000UL

// DRV8833-style H-bridge, channel A drives the reel motor.
#define PIN_REEL_IN1 9      // OC1A: PWM (timer 1, 8-bit phase correct, ~490 Hz)
#define PIN_REEL_IN2 10     // OC1B: held low (one direction only: the worm gear winds)
#define PIN_BRIDGE_NSLEEP 8 // high = bridge enabled

// Latch-release switch: closes to GND while the latch holds (internal pull-up).
// LOW = latched (docked, cocked), HIGH = released. On INT0 for an exact release stamp.
#define PIN_LATCH 2

// Battery (2S LiPo) through a 10k/10k divider on A0; AVcc reference.
#define PIN_BATTERY A0
#define BATTERY_DIVIDER 2
#define ADC_REF_MV 5000UL
#define BATTERY_LOW_MV 6400      // 3.2 V per cell: BATTERY fault bit

#define PIN_LED 13

// Latch geometry: the trigger angle theta0 at which the latch opens (rad * 1e6), reported in
// the LATCH_RELEASE event; the demonstrator's value (src/clover_sim/config/demonstrator.yaml).
#ifndef THETA0_URAD
#define THETA0_URAD 66000L
#endif
