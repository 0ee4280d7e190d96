// A WebSocket that reconnects by itself with exponential backoff and says when it is stale.
// Events: "snapshot" (detail: the parsed JSON), "status" (detail: {status, since, retryIn}).
// status: "connecting" | "live" | "stale" (open but nothing for > staleAfterS) | "offline".
// The server sends at least one snapshot per second, so silence means a dead link: after
// deadAfterS without a message the socket is closed and reopened.

export class LiveSocket extends EventTarget {
  constructor(path, { staleAfterS = 2, deadAfterS = 6, minDelayS = 0.5, maxDelayS = 5 } = {}) {
    super();
    const proto = location.protocol === "https:" ? "wss:" : "ws:";
    this.url = `${proto}//${location.host}${path}`;
    this.staleAfterS = staleAfterS;
    this.deadAfterS = deadAfterS;
    this.minDelayS = minDelayS;
    this.maxDelayS = maxDelayS;
    this.status = "connecting";
    this.lastMessageAt = null;
    this.attempts = 0;
    this.retryAt = null;
    this.ws = null;
    this.reconnects = 0;
  }

  start() {
    this._connect();
    this._watchdog = setInterval(() => this._check(), 250);
    return this;
  }

  /** Seconds since the last message (null: none yet). */
  silence() {
    return this.lastMessageAt === null ? null : (performance.now() - this.lastMessageAt) / 1000;
  }

  _setStatus(status) {
    if (status === this.status) return;
    this.status = status;
    this.dispatchEvent(new CustomEvent("status", { detail: { status } }));
  }

  _connect() {
    this.retryAt = null;
    this._setStatus(this.lastMessageAt === null ? "connecting" : this.status);
    let ws;
    try {
      ws = new WebSocket(this.url);
    } catch (err) {
      this._scheduleReconnect();
      return;
    }
    this.ws = ws;
    ws.onmessage = (ev) => {
      let data;
      try {
        data = JSON.parse(ev.data);
      } catch (err) {
        return;
      }
      this.lastMessageAt = performance.now();
      this.attempts = 0;
      this._setStatus("live");
      this.dispatchEvent(new CustomEvent("snapshot", { detail: data }));
    };
    ws.onclose = () => {
      if (this.ws !== ws) return;
      this.ws = null;
      this._setStatus("offline");
      this._scheduleReconnect();
    };
    ws.onerror = () => {
      /* onclose follows */
    };
  }

  _scheduleReconnect() {
    const base = Math.min(this.maxDelayS, this.minDelayS * 2 ** this.attempts);
    const delay = base * (0.75 + 0.5 * Math.random());
    this.attempts += 1;
    this.reconnects += 1;
    this.retryAt = performance.now() + delay * 1000;
    setTimeout(() => this._connect(), delay * 1000);
  }

  _check() {
    const silence = this.silence();
    if (this.ws && this.ws.readyState === WebSocket.OPEN && silence !== null) {
      if (silence > this.deadAfterS) {
        this.ws.close();
      } else if (silence > this.staleAfterS) {
        this._setStatus("stale");
      }
    }
    this.dispatchEvent(new CustomEvent("tick"));
  }

  /** Seconds until the next reconnection attempt, or null. */
  retryIn() {
    return this.retryAt === null ? null : Math.max(0, (this.retryAt - performance.now()) / 1000);
  }
}
