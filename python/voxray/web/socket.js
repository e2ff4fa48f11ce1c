// The connection to the viewer's server: JSON text both ways, binary images from the server
// (uint32 little-endian header length, JSON header, encoded image).

export function connect(onText, onBinary, onClose) {
  const token = new URLSearchParams(location.search).get("token") || "";
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  const ws = new WebSocket(`${proto}//${location.host}/ws?token=${encodeURIComponent(token)}`);
  ws.binaryType = "arraybuffer";
  let sent = 0;
  ws.onmessage = (ev) => {
    if (typeof ev.data === "string") {
      onText(JSON.parse(ev.data));
      return;
    }
    const view = new DataView(ev.data);
    const n = view.getUint32(0, true);
    const header = JSON.parse(new TextDecoder().decode(new Uint8Array(ev.data, 4, n)));
    onBinary(header, new Uint8Array(ev.data, 4 + n));
  };
  ws.onclose = (ev) => onClose(ev);
  return {
    send(msg) {
      if (ws.readyState === WebSocket.OPEN) {
        ws.send(JSON.stringify(msg));
        sent += 1;
      }
    },
    get sent() { return sent; },
  };
}

// An encoded image (PNG or JPEG bytes) → an ImageBitmap.
export function decode(bytes, format) {
  const type = format === "jpeg" ? "image/jpeg" : "image/png";
  return createImageBitmap(new Blob([bytes], { type }));
}

// Saves bytes (or text) as a file the browser downloads.
export function download(data, name, type) {
  const url = URL.createObjectURL(new Blob([data], { type }));
  const a = document.createElement("a");
  a.href = url;
  a.download = name;
  document.body.appendChild(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
}
