// Loads a page in headless Chromium (software WebGL) and screenshots it until told to stop.
// Usage: node screenshots.cjs URL OUT_DIR DEADLINE_S; puppeteer-core is found in $PUPPETEER_DIR.
// Prints "shot PATH" after each screenshot; a line "done" on stdin ends it. The test that runs
// it decides from the pixels when the page shows what it waits for (no fixed wait here).
const path = require('path');
const readline = require('readline');
const puppeteer = require(path.join(process.env.PUPPETEER_DIR, 'node_modules', 'puppeteer-core'));

const [url, outDir, deadlineS] = process.argv.slice(2);
let done = false;
readline.createInterface({input: process.stdin}).on('line', (line) => { if (line.trim() === 'done') done = true; })
  .on('close', () => { done = true; });

(async () => {
  const browser = await puppeteer.launch({
    executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
    headless: true,
    args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--ignore-gpu-blocklist',
           '--window-size=1600,1000', '--disable-background-networking', '--disable-component-update',
           '--disable-sync', '--no-first-run'],
  });
  const page = await browser.newPage();
  await page.setViewport({width: 1600, height: 1000});
  await page.goto(url, {waitUntil: 'load', timeout: 1000 * Number(deadlineS)});
  const deadline = Date.now() + 1000 * Number(deadlineS);
  for (let i = 0; !done && Date.now() < deadline; i++) {
    const file = path.join(outDir, `shot-${i}.png`);
    await page.screenshot({path: file, optimizeForSpeed: true});
    process.stdout.write(`shot ${file}\n`);
    await new Promise((resolve) => setImmediate(resolve));  // let stdin's "done" in
  }
  // no browser.close(): on a busy software renderer it took 8 s or more. The exit kills the
  // browser's process group (puppeteer's exit hook sends it SIGKILL), so nothing is left
  process.exit(0);
})().catch((err) => { console.error(String(err && err.stack || err)); process.exit(1); });
