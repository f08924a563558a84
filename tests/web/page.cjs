// Opens a page in headless Chromium, screenshots it whole, and prints what it shows as JSON:
// the title, each table's rows (cell texts), each image's decoded size, each link's href, each
// <code>'s text, and every request the page made (a self-contained page makes none beyond its own file).
// Usage: node page.cjs URL SCREENSHOT; puppeteer-core is found in $PUPPETEER_DIR.
const path = require('path');
const puppeteer = require(path.join(process.env.PUPPETEER_DIR, 'node_modules', 'puppeteer-core'));

const [url, shot] = process.argv.slice(2);
(async () => {
  const browser = await puppeteer.launch({
    executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
    headless: true,
    args: ['--no-sandbox', '--disable-gpu', '--window-size=1400,1000', '--disable-background-networking',
           '--disable-component-update', '--disable-sync', '--no-first-run'],
  });
  const page = await browser.newPage();
  await page.setViewport({width: 1400, height: 1000});
  const requests = [];
  page.on('request', (r) => requests.push(r.url().slice(0, 60)));
  await page.goto(url, {waitUntil: 'load', timeout: 120000});
  const shown = await page.evaluate(() => ({
    title: document.title,
    tables: [...document.querySelectorAll('table')].map((t) => [...t.rows].map((r) => [...r.cells].map((c) => c.innerText))),
    images: [...document.images].map((i) => ({complete: i.complete, width: i.naturalWidth, height: i.naturalHeight})),
    links: [...document.querySelectorAll('a[href]')].map((a) => a.href),
    code: [...document.querySelectorAll('code')].map((c) => c.innerText),
  }));
  shown.requests = requests;
  await page.screenshot({path: shot, fullPage: true});
  process.stdout.write(JSON.stringify(shown) + '\n');
  // no browser.close() (seconds on a busy machine): the exit kills the browser's process
  // group (puppeteer's exit hook sends it SIGKILL), so nothing is left; on an error too
  process.exit(0);
})().catch((err) => { console.error(String(err && err.stack || err)); process.exit(1); });
