// Screenshot of the Rerun web viewer in headless Chromium (software WebGL on SwiftShader).
// Normally run by screenshot.sh; see its header for what it needs.
//
// usage: node webshot.js URL OUT.png [maxWaitSeconds=180] [WxH=1280x800]
//   URL   the web viewer page, with `?renderer=webgl&url=<rerun+http://.../proxy>`
//         (WebGPU on SwiftShader crashes: "createBuffer ... too large")
// env:  HOLD=S     live stream: shoot S seconds after the viewer is up, instead of waiting
//                  for the picture to stop changing (a live view never does)
//       KEYS="K K"  keys to press once the viewer is up (playwright names, e.g. ArrowLeft to step
//                  the time cursor one logged time back), then the picture is awaited as usual
//       CHROMIUM   the browser (default /usr/bin/chromium)
//       VERBOSE=1  print the page's console; TIMING=1 print each poll
//
// Without HOLD it waits until the viewer area (below the top bar, whose latency text keeps
// changing) is identical in 2 consecutive polls 2 s apart, or until maxWaitSeconds.
// Exit 2 if the viewer reported a crash (the error page is still saved to OUT.png).
const { chromium } = require('playwright-core');

(async () => {
  const [url, out, maxS = '180', size = '1280x800'] = process.argv.slice(2);
  if (!url || !out) {
    console.error('usage: node webshot.js URL OUT.png [maxWaitSeconds=180] [WxH=1280x800]');
    process.exit(64);
  }
  const [w, h] = size.split('x').map(Number);
  const hold = process.env.HOLD ? Number(process.env.HOLD) : null;
  const t0 = Date.now();
  const secs = () => ((Date.now() - t0) / 1000).toFixed(1);
  const browser = await chromium.launch({
    executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
    headless: true,
    args: ['--no-sandbox', '--disable-dev-shm-usage',
           '--use-gl=angle', '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
           '--ignore-gpu-blocklist'],
  });
  let crashed = null;
  const page = await browser.newPage({ viewport: { width: w, height: h } });
  page.on('console', m => {
    const t = m.text();
    if (t.includes('Rerun has crashed') || t.includes('panicked at')) crashed = crashed || t.slice(0, 400);
    if (process.env.VERBOSE || m.type() === 'error') console.error('[console]', m.type(), t.slice(0, 300));
  });
  page.on('pageerror', e => console.error('[pageerror]', e.message));
  await page.goto(url, { waitUntil: 'load' });
  const clip = { x: 0, y: 40, width: w, height: h - 40 };
  let prev = null, stable = 0, readyAt = null;
  while ((Date.now() - t0) / 1000 < Number(maxS)) {
    await page.waitForTimeout(2000);
    if (crashed) break;
    // the viewer draws into a <canvas>; wait until it exists and the loading screen is gone
    const ready = await page.evaluate(() => !!document.querySelector('canvas') &&
      !document.body.innerText.includes('Starting viewer') && !document.body.innerText.includes('Loading'));
    if (!ready) { if (process.env.TIMING) console.error('not ready', secs()); continue; }
    if (readyAt === null) {
      readyAt = Date.now();
      if (process.env.TIMING) console.error('ready', secs());
      if (process.env.KEYS) {
        await page.focus('canvas').catch(() => {});
        for (const k of process.env.KEYS.split(/\s+/).filter(Boolean)) {
          await page.keyboard.press(k);
          await page.waitForTimeout(300);
        }
      }
    }
    if (hold !== null) {
      if ((Date.now() - readyAt) / 1000 >= hold) { stable = 2; break; }
      continue;
    }
    const buf = await page.screenshot({ clip, timeout: 120000 });
    if (process.env.TIMING) console.error('poll', secs(), 'same=', !!(prev && buf.equals(prev)));
    if (prev && buf.equals(prev)) { if (++stable >= 2) break; } else stable = 0;
    prev = buf;
  }
  await page.screenshot({ path: out, timeout: 120000 });
  await browser.close();
  if (crashed) { console.error(`viewer crashed (screenshot of the error page in ${out}):`, crashed); process.exit(2); }
  const how = hold !== null ? (stable >= 2 ? ` (${hold}s after the viewer came up)` : ' (viewer never came up; timed out)')
                            : (stable >= 2 ? '' : ' (never became stable; timed out)');
  console.error(`saved ${out} after ${secs()}s${how}`);
})().catch(e => { console.error(e); process.exit(1); });
