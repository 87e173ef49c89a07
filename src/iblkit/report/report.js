// iblkit report: client-side tone mapping of the HDR figures and the before/after sliders.
// No network, no libraries: the page works from a file:// URL.
(function () {
  "use strict";
  const LUT = JSON.parse(document.getElementById("iblkit-lut").textContent);

  function decode(fig) {
    const bin = atob(fig.dataset.pixels);
    const bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    const codes = new Uint16Array(bytes.buffer);   // little-endian, as every browser's platform is
    const lo = parseFloat(fig.dataset.lo), step = parseFloat(fig.dataset.span) / 65534;
    const v = new Float32Array(codes.length);
    for (let i = 0; i < codes.length; i++) v[i] = codes[i] ? Math.pow(2, lo + (codes[i] - 1) * step) : 0;
    return v;
  }

  function srgb(x) {  // IEC 61966-2-1
    x = x < 0 ? 0 : (x > 1 ? 1 : x);
    return x <= 0.0031308 ? 12.92 * x : 1.055 * Math.pow(x, 1 / 2.4) - 0.055;
  }

  function draw(fig) {
    const canvas = fig.querySelector("canvas.pic");
    const ctx = canvas.getContext("2d");
    const img = ctx.createImageData(canvas.width, canvas.height);
    const v = fig._hdr, out = img.data, n = canvas.width * canvas.height;
    const ev = parseFloat(fig.querySelector("input.ev").value);
    const mode = fig.querySelector("select.view").value;
    fig.querySelector("output.evout").textContent = (ev >= 0 ? "+" : "") + ev.toFixed(2) + " EV";
    fig.querySelector(".scale").style.display = mode === "false" ? "" : "none";
    fig.querySelector("input.ev").disabled = mode === "false";
    if (mode === "false") {
      const lmin = parseFloat(fig.dataset.lmin), lmax = parseFloat(fig.dataset.lmax);
      for (let i = 0; i < n; i++) {
        const L = 0.2126 * v[3 * i] + 0.7152 * v[3 * i + 1] + 0.0722 * v[3 * i + 2];
        let t = L > 0 ? (Math.log10(L) - lmin) / (lmax - lmin) : 0;
        const k = 3 * Math.round(255 * (t < 0 ? 0 : (t > 1 ? 1 : t)));
        out[4 * i] = LUT[k]; out[4 * i + 1] = LUT[k + 1]; out[4 * i + 2] = LUT[k + 2]; out[4 * i + 3] = 255;
      }
    } else {
      const g = Math.pow(2, ev);
      for (let i = 0; i < n; i++) {
        out[4 * i] = Math.round(255 * srgb(v[3 * i] * g));
        out[4 * i + 1] = Math.round(255 * srgb(v[3 * i + 1] * g));
        out[4 * i + 2] = Math.round(255 * srgb(v[3 * i + 2] * g));
        out[4 * i + 3] = 255;
      }
    }
    ctx.putImageData(img, 0, 0);
    fig.dispatchEvent(new Event("iblkit:drawn"));
  }

  function drawBar(fig) {
    const bar = fig.querySelector("canvas.bar"), ctx = bar.getContext("2d");
    for (let x = 0; x < bar.width; x++) {
      const k = 3 * Math.round(255 * x / (bar.width - 1));
      ctx.fillStyle = "rgb(" + LUT[k] + "," + LUT[k + 1] + "," + LUT[k + 2] + ")";
      ctx.fillRect(x, 0, 1, bar.height);
    }
  }

  function initHdr(fig) {
    fig._hdr = decode(fig);
    fig.querySelector("select.view").value = fig.dataset.view || "tone";
    fig.querySelector("input.ev").addEventListener("input", () => draw(fig));
    fig.querySelector("select.view").addEventListener("change", () => draw(fig));
    drawBar(fig);
    draw(fig);
  }

  function initSlider(fig) {
    const s = fig.querySelector("input.ba-slider");
    const after = fig.querySelector("img.after"), line = fig.querySelector(".ba-line");
    const move = () => {
      after.style.clipPath = "inset(0 " + (100 - parseFloat(s.value)) + "% 0 0)";
      line.style.left = s.value + "%";
    };
    s.addEventListener("input", move);
    move();
  }

  // ILF probe picker: a select, or a click on the mosaic, shows that probe enlarged with its numbers
  function initIlfPicker(pick) {
    const mos = document.getElementById(pick.dataset.mosaic);
    const probes = JSON.parse(pick.querySelector("script.probes").textContent);
    const ni = parseInt(pick.dataset.ni, 10), nj = parseInt(pick.dataset.nj, 10);
    const t = parseInt(pick.dataset.tile, 10);
    const sel = pick.querySelector("select.probe"), big = pick.querySelector("canvas.probe");
    const src = mos.querySelector("canvas.pic"), box = mos.querySelector("svg rect.sel");
    const show = () => {
      const k = parseInt(sel.value, 10), p = probes[k];
      const ctx = big.getContext("2d");
      ctx.imageSmoothingEnabled = false;
      ctx.drawImage(src, p.i * t, p.j * t, t, t, 0, 0, big.width, big.height);
      box.setAttribute("x", p.i * t);
      box.setAttribute("y", p.j * t);
      pick.querySelectorAll("[data-k]").forEach(td => { td.textContent = p.values[td.dataset.k]; });
      pick.dataset.shown = String(k);
    };
    sel.addEventListener("change", show);
    src.addEventListener("click", ev => {
      const r = src.getBoundingClientRect();
      const i = Math.min(ni - 1, Math.max(0, Math.floor((ev.clientX - r.left) / r.width * ni)));
      const j = Math.min(nj - 1, Math.max(0, Math.floor((ev.clientY - r.top) / r.height * nj)));
      sel.value = String(j * ni + i);
      show();
    });
    mos.addEventListener("iblkit:drawn", show);
    sel.value = pick.dataset.start;
    show();
  }

  document.querySelectorAll("figure.hdr").forEach(initHdr);
  document.querySelectorAll("figure.ilf-pick").forEach(initIlfPicker);
  document.querySelectorAll("figure.ba").forEach(initSlider);
  document.body.dataset.ready = "1";
})();
