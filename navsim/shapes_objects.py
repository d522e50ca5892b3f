"""Models of small objects that stand on receptacles (see `navsim.parts`)."""

from __future__ import annotations

import numpy as np  # noqa: F401

from navsim.parts import DARK, METAL, WHITE, Part, ball, box, cyl, shade


def toaster(rng, w, d, h, c):
    return [
        box(w, d, h, 0, 0, 0, c),
        box(w * 0.7, 0.025, 0.01, 0, -d * 0.2, h, DARK),
        box(w * 0.7, 0.025, 0.01, 0, d * 0.2, h, DARK),
        box(0.03, 0.02, 0.05, w / 2, 0, h * 0.6, DARK),
    ]


def microwave(rng, w, d, h, c):
    return [
        box(w, d, h, 0, 0, 0, c),
        box(w * 0.62, 0.01, h * 0.7, -w * 0.13, d / 2, h * 0.15, DARK),
        box(w * 0.16, 0.01, h * 0.6, w * 0.36, d / 2, h * 0.2, shade(c, 0.6)),
    ]


def coffee_maker(rng, w, d, h, c):
    return [
        box(w, d, 0.05, 0, 0, 0, c),
        box(w, d * 0.45, h, 0, -d * 0.275, 0, c),
        box(w, d, 0.08, 0, 0, h - 0.08, c),
        cyl(w * 0.3, h * 0.4, 0, d * 0.15, 0.05, (0.25, 0.15, 0.1, 1)),
    ]


def bowl(rng, w, d, h, c):
    return [
        cyl(w * 0.3, h * 0.3, 0, 0, 0, c),
        cyl(w / 2, h * 0.7, 0, 0, h * 0.3, c),
        cyl(w / 2 - 0.012, 0.005, 0, 0, h, shade(c, 0.75)),
    ]


def cardboard(rng, w, d, h, c):
    return [box(w, d, h, 0, 0, 0, c), box(w, 0.03, 0.005, 0, 0, h, (0.8, 0.75, 0.6, 1))]


def pot(rng, w, d, h, c):
    return [cyl(w / 2, h, 0, 0, 0, c), box(w * 1.4, 0.03, 0.02, 0, 0, h * 0.8, DARK)]


def kettle(rng, w, d, h, c):
    return [
        cyl(w / 2, h * 0.8, 0, 0, 0, c),
        cyl(w * 0.35, h * 0.2, 0, 0, h * 0.8, c),
        box(0.03, 0.06, 0.03, 0, d / 2, h * 0.6, c),
        box(0.03, 0.03, h * 0.5, 0, -d / 2, h * 0.4, DARK),
    ]


def plate(rng, w, d, h, c):
    return [cyl(w / 2, h, 0, 0, 0, c)]


def cup(rng, w, d, h, c):
    return [cyl(w / 2, h, 0, 0, 0, c), box(0.015, 0.02, h * 0.5, w / 2 + 0.01, 0, h * 0.25, c)]


def apple(rng, w, d, h, c):
    return [ball(w / 2, 0, 0, w / 2, c), cyl(0.004, 0.02, 0, 0, w, (0.3, 0.2, 0.1, 1))]


def pillow(rng, w, d, h, c):
    return [
        box(w, d, h, 0, 0, 0, c),
        box(w * 0.6, d + 0.005, h * 0.3, 0, 0, h * 0.35, shade(c, 0.85)),
    ]


def laptop(rng, w, d, h, c):
    screen = Part(
        "box", (w / 2, 0.008, d / 2 * 0.95), (0, -d / 2 + 0.1, d * 0.42), c, (-0.3, 0.0, 0.0)
    )
    return [
        box(w, d, 0.02, 0, 0, 0, c),
        box(w * 0.8, d * 0.45, 0.002, 0, d * 0.15, 0.02, DARK),
        screen,
        Part(
            "box",
            (w / 2 * 0.9, 0.002, d / 2 * 0.85),
            (0, -d / 2 + 0.11, d * 0.42),
            (0.25, 0.45, 0.75, 1),
            (-0.3, 0.0, 0.0),
        ),
    ]


def book(rng, w, d, h, c):
    return [box(w, d, h, 0, 0, 0, c), box(w - 0.01, d * 0.95, h * 0.8, 0.006, 0, h * 0.1, WHITE)]


def vase(rng, w, d, h, c):
    return [
        cyl(w * 0.35, h * 0.6, 0, 0, 0, c),
        ball(w / 2, 0, 0, h * 0.55, c),
        cyl(w * 0.2, h * 0.3, 0, 0, h * 0.7, c),
    ]


def lamp(rng, w, d, h, c):
    return [
        cyl(w * 0.3, 0.03, 0, 0, 0, shade(c, 0.6)),
        cyl(0.012, h * 0.55, 0, 0, 0.03, METAL),
        cyl(w / 2, h * 0.42, 0, 0, h * 0.58, c),
    ]


def alarm_clock(rng, w, d, h, c):
    face = Part("cylinder", (h * 0.38, 0.01), (0, d / 2, h * 0.5), WHITE, (np.pi / 2, 0, 0))
    return [
        box(w, d, h, 0, 0, 0, c),
        face,
        box(0.004, 0.004, h * 0.3, 0, d / 2 + 0.01, h * 0.5, DARK),
    ]


def cellphone(rng, w, d, h, c):
    return [box(w, d, h, 0, 0, 0, c), box(w * 0.9, d * 0.9, 0.002, 0, 0, h, DARK)]


def toilet_paper(rng, w, d, h, c):
    return [cyl(w / 2, h, 0, 0, 0, c), cyl(w * 0.18, h + 0.004, 0, 0, 0, (0.6, 0.5, 0.35, 1))]


def soap_bottle(rng, w, d, h, c):
    return [
        cyl(w / 2, h * 0.75, 0, 0, 0, c),
        cyl(w * 0.2, h * 0.15, 0, 0, h * 0.75, WHITE),
        box(0.012, 0.035, 0.012, 0, 0.012, h * 0.9, WHITE),
    ]


def towel(rng, w, d, h, c):
    return [box(w, d, h, 0, 0, 0, c), box(w, d + 0.004, 0.03, 0, 0, h * 0.12, shade(c, 0.7))]


def spray_bottle(rng, w, d, h, c):
    return [
        cyl(w / 2, h * 0.7, 0, 0, 0, c),
        cyl(w * 0.25, h * 0.15, 0, 0, h * 0.7, WHITE),
        box(0.02, 0.05, 0.03, 0, 0.015, h * 0.85, WHITE),
    ]


def candle(rng, w, d, h, c):
    return [cyl(w / 2, h, 0, 0, 0, c), cyl(0.004, 0.015, 0, 0, h, DARK)]


def light_switch(rng, w, d, h, c):
    return [
        box(w, d, h, 0, 0, 0, c),
        box(w * 0.3, 0.012, h * 0.35, 0, d / 2, h * 0.32, shade(c, 0.8)),
    ]
