// B's glimpse pyramid around the gaze, as cogmodel/vision/glimpse.py's GlimpseSensor.from_image
// makes it, and the view a person sees of it (cogmodel.vision.glimpse.as_seen). Every array is
// channel-major: index (c * height + y) * width + x. A test compares these, value for value,
// with the Python code in a real browser (tests/test_play_browser.py).
"use strict";

const Glimpse = (() => {
  // The sprites (type, 3, c, c) from the setup's base64 of little-endian float32 values.
  function sprites(setup) {
    const bytes = Uint8Array.from(atob(setup.sprites), (ch) => ch.charCodeAt(0));
    const view = new DataView(bytes.buffer), out = new Float64Array(bytes.length / 4);
    for (let i = 0; i < out.length; i++) out[i] = view.getFloat32(4 * i, true);
    return out;
  }

  // The board image (3, H_px, W_px): each cell's sprite (from sprites()) by its type.
  function boardImage(setup, spriteData, board) {
    const c = setup.cell_px, w = setup.width * c, h = setup.height * c, size = 3 * c * c;
    const img = new Float64Array(3 * h * w);
    for (let row = 0; row < setup.height; row++) {
      for (let col = 0; col < setup.width; col++) {
        const at = board[row][col] * size;
        for (let ch = 0; ch < 3; ch++) {
          for (let y = 0; y < c; y++) {
            const src = at + (ch * c + y) * c, base = (ch * h + row * c + y) * w + col * c;
            for (let x = 0; x < c; x++) img[base + x] = spriteData[src + x];
          }
        }
      }
    }
    return { data: img, w, h };
  }

  // Level i of the pyramid: the image averaged over blocks of k = block_px[i] px.
  function levels(setup, image) {
    return setup.block_px.map((k) => {
      const w = image.w / k, h = image.h / k, out = new Float64Array(3 * w * h);
      for (let ch = 0; ch < 3; ch++) {
        for (let y = 0; y < h; y++) {
          for (let x = 0; x < w; x++) {
            let sum = 0;
            for (let dy = 0; dy < k; dy++) {
              const base = (ch * image.h + y * k + dy) * image.w + x * k;
              for (let dx = 0; dx < k; dx++) sum += image.data[base + dx];
            }
            out[(ch * h + y) * w + x] = Math.fround(sum / (k * k));
          }
        }
      }
      return { data: out, w, h, k };
    });
  }

  // (size x size) Gaussian blur matrix of sigma px, truncated at 3 sigma and renormalised at
  // the border, stored as float32 (blur_matrices); sigma 0 is the identity.
  function blurMatrix(size, sigma) {
    const m = new Float64Array(size * size);
    for (let i = 0; i < size; i++) {
      if (sigma <= 0) { m[i * size + i] = 1; continue; }
      let total = 0;
      for (let j = 0; j < size; j++) {
        const d = i - j;
        const w = Math.abs(d) <= Math.ceil(3 * sigma) ? Math.exp(-0.5 * (d / sigma) ** 2) : 0;
        m[i * size + j] = w;
        total += w;
      }
      for (let j = 0; j < size; j++) m[i * size + j] = Math.fround(m[i * size + j] / total);
    }
    return m;
  }

  function blurs(setup) {
    return setup.block_px.map((_, i) => blurMatrix(setup.patch_px, setup.rho_smear * 2 ** i));
  }

  // The pyramid at gaze (gx, gy) image px: per scale its origin (level px) and its blurred
  // patch (3, p, p), zeros outside the image.
  function pyramid(setup, lv, mats, gx, gy) {
    const p = setup.patch_px;
    return lv.map((level, i) => {
      const k = level.k;
      const ox = Math.floor(gx / k + (0.5 - p / 2)), oy = Math.floor(gy / k + (0.5 - p / 2));
      const cut = new Float64Array(3 * p * p);
      for (let ch = 0; ch < 3; ch++) {
        for (let y = 0; y < p; y++) {
          const ly = oy + y;
          if (ly < 0 || ly >= level.h) continue;
          for (let x = 0; x < p; x++) {
            const lx = ox + x;
            if (lx >= 0 && lx < level.w) cut[(ch * p + y) * p + x] = level.data[(ch * level.h + ly) * level.w + lx];
          }
        }
      }
      const m = mats[i], tmp = new Float64Array(3 * p * p), out = new Float64Array(3 * p * p);
      for (let ch = 0; ch < 3; ch++) {  // x first (patch @ M^T), then y (M @ .), as the sensor
        const o = ch * p * p;
        for (let y = 0; y < p; y++) {
          for (let x = 0; x < p; x++) {
            let s = 0;
            for (let j = 0; j < p; j++) s += cut[o + y * p + j] * m[x * p + j];
            tmp[o + y * p + x] = s;
          }
        }
        for (let y = 0; y < p; y++) {
          for (let x = 0; x < p; x++) {
            let s = 0;
            for (let j = 0; j < p; j++) s += m[y * p + j] * tmp[o + j * p + x];
            out[o + y * p + x] = s;
          }
        }
      }
      return { origin: [ox, oy], k, patch: out };
    });
  }

  // What a person sees (3, H_px, W_px): each image px shows the finest patch that covers it,
  // upsampled by its block; px no patch covers are black.
  function asSeen(setup, pyr, w, h) {
    const p = setup.patch_px, out = new Float64Array(3 * w * h);
    for (let i = pyr.length - 1; i >= 0; i--) {
      const { origin, k, patch } = pyr[i];
      const x0 = origin[0] * k, y0 = origin[1] * k;
      for (let y = Math.max(0, y0); y < Math.min(h, y0 + p * k); y++) {
        const py = Math.floor((y - y0) / k);
        for (let x = Math.max(0, x0); x < Math.min(w, x0 + p * k); x++) {
          const px = Math.floor((x - x0) / k);
          for (let ch = 0; ch < 3; ch++) out[(ch * h + y) * w + x] = patch[(ch * p + py) * p + px];
        }
      }
    }
    return out;
  }

  // RGBA bytes of a (3, h, w) image in [0, 1], for a canvas's ImageData.
  function toRGBA(img, w, h) {
    const out = new Uint8ClampedArray(4 * w * h);
    for (let y = 0; y < h; y++) {
      for (let x = 0; x < w; x++) {
        const q = 4 * (y * w + x);
        for (let ch = 0; ch < 3; ch++) out[q + ch] = Math.round(255 * img[(ch * h + y) * w + x]);
        out[q + 3] = 255;
      }
    }
    return out;
  }

  return { sprites, boardImage, levels, blurMatrix, blurs, pyramid, asSeen, toRGBA };
})();
