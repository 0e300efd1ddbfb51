// Frame timing: refresh-rate estimate, frame-interval statistics, dropped frames, and the
// environment report (browser, OS, cross-origin isolation, timer resolution).

export function summarise(intervals) {
  const n = intervals.length;
  if (!n) return { frames: 0, mean: 0, sd: 0, median: 0, p95: 0, max: 0, dropped: 0 };
  const sorted = Array.from(intervals).sort((a, b) => a - b);
  const mean = intervals.reduce((s, v) => s + v, 0) / n;
  const variance = n > 1 ? intervals.reduce((s, v) => s + (v - mean) ** 2, 0) / (n - 1) : 0;
  const median = sorted[Math.floor(n / 2)];
  const p95 = sorted[Math.min(n - 1, Math.floor(0.95 * n))];
  // A frame interval of k medians means k - 1 frames were not produced.
  let dropped = 0;
  for (const v of intervals) {
    if (v > 1.5 * median) dropped += Math.round(v / median) - 1;
  }
  return { frames: n, mean, sd: Math.sqrt(variance), median, p95, max: sorted[n - 1], dropped };
}

export class FrameStats {
  constructor() {
    this.intervals = [];
    this.last = null;
    this.lateOnsets = 0;
    this.hidden = 0;
  }

  frame(timestamp) {
    if (this.last !== null) this.intervals.push(timestamp - this.last);
    this.last = timestamp;
  }

  pause() {
    this.last = null; // the gap of a paused trial is not a dropped frame
  }

  median() {
    if (this.intervals.length < 5) return 1000 / 60;
    const recent = this.intervals.slice(-120).sort((a, b) => a - b);
    return recent[Math.floor(recent.length / 2)];
  }

  report() {
    return Object.assign(summarise(this.intervals), {
      late_onsets: this.lateOnsets,
      hidden: this.hidden,
    });
  }
}

// Measure the display's frame interval over `frames` frames before the study starts.
export function measureRefresh(frames = 40) {
  return new Promise((resolve) => {
    const stats = new FrameStats();
    let count = 0;
    function tick(timestamp) {
      stats.frame(timestamp);
      count += 1;
      if (count <= frames) {
        requestAnimationFrame(tick);
      } else {
        const median = stats.median();
        resolve({ hz: median > 0 ? 1000 / median : null, median, summary: stats.report() });
      }
    }
    requestAnimationFrame(tick);
  });
}

// The smallest step performance.now() takes (5 us when cross-origin isolated, 100 us else).
export function timerResolution() {
  let smallest = Infinity;
  for (let i = 0; i < 20; i += 1) {
    const start = performance.now();
    let next = performance.now();
    while (next === start) next = performance.now();
    smallest = Math.min(smallest, next - start);
  }
  return smallest;
}

function browserAndOs() {
  const ua = navigator.userAgent;
  const data = navigator.userAgentData;
  let browser = "";
  if (data && data.brands) {
    const brand = data.brands.find((b) => !/Not.?A.?Brand|Chromium/i.test(b.brand));
    const chromium = data.brands.find((b) => /Chromium/i.test(b.brand));
    const pick = brand || chromium;
    if (pick) browser = `${pick.brand} ${pick.version}`;
  }
  if (!browser) {
    const match =
      /(Edg|OPR|Firefox|Chrome|Version)\/(\d+)/.exec(ua) || /(Safari)\/(\d+)/.exec(ua);
    if (match) {
      const names = { Edg: "Edge", OPR: "Opera", Version: "Safari" };
      browser = `${names[match[1]] || match[1]} ${match[2]}`;
    }
  }
  let os = (data && data.platform) || "";
  if (!os) {
    const systems = [
      [/Windows/, "Windows"], [/Android/, "Android"], [/iPhone|iPad/, "iOS"],
      [/Mac OS X/, "macOS"], [/CrOS/, "ChromeOS"], [/Linux/, "Linux"],
    ];
    const found = systems.find(([re]) => re.test(ua));
    os = found ? found[1] : "";
  }
  return { browser: browser.slice(0, 60), os: os.slice(0, 60) };
}

export function environmentReport(refresh) {
  const { browser, os } = browserAndOs();
  return {
    type: "env",
    user_agent: navigator.userAgent.slice(0, 400),
    browser,
    os,
    coi: Boolean(window.crossOriginIsolated),
    timer_res_ms: Math.min(1000, timerResolution()),
    refresh_hz: refresh && refresh.hz ? Math.min(1000, Math.max(1, refresh.hz)) : null,
    screen_w: Math.round(window.screen.width || 0),
    screen_h: Math.round(window.screen.height || 0),
    dpr: Math.min(20, window.devicePixelRatio || 1),
  };
}
