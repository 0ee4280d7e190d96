// <tla-health>: active-map health: signals fresh or stale, services alive with their
// rejected-message counters, and this HMI's own. Set `.data` to a site snapshot's `health`.
// Messages superseded (load shedding: a newer one of the same sender replaced them) are shown
// apart, muted: they are no error. Mirrors `data-stale` (stale signals), `data-rejected`
// (messages rejected, all services) and `data-superseded`.

const SHED = new Set(["superseded"]);

function esc(text) {
  return String(text).replace(/[&<>"']/g, (c) => `&#${c.charCodeAt(0)};`);
}

class TlaHealth extends HTMLElement {
  set data(health) {
    this._health = health;
    this.render();
  }

  render() {
    const hv = this._health;
    if (!hv) {
      this.innerHTML = "<p>Waiting for data…</p>";
      return;
    }
    this.dataset.stale = String(hv.signals_stale.length);
    this.dataset.rejected = String(hv.rejected_total);
    this.dataset.superseded = String(hv.superseded_total ?? 0);
    const badges = [
      ...hv.signals_fresh.map((id) => `<span class="badge fresh" data-signal="${esc(id)}">${esc(id)} fresh</span>`),
      ...hv.signals_stale.map((id) => `<span class="badge stale" data-signal="${esc(id)}">${esc(id)} stale</span>`),
    ].join(" ");
    const rows = [...hv.services, hv.hmi]
      .map((s) => {
        const alive = s.alive === true ? "is-alive" : s.alive === false ? "is-gone" : "is-unknown";
        const reasons = Object.entries(s.rejected).flatMap(([key, byReason]) =>
          Object.entries(byReason).map(([r, n]) => ({ key, r, n })),
        );
        const detail = [
          ...reasons.filter((x) => !SHED.has(x.r)).map((x) => `${esc(x.key)} ${esc(x.r)}: ${x.n}`),
          ...reasons
            .filter((x) => SHED.has(x.r))
            .map((x) => `<span class="shed" title="replaced by a newer one before it was served">${esc(x.key)} ${esc(x.r)}: ${x.n}</span>`),
        ].join(", ");
        return (
          `<tr><td class="svc"><span class="alive ${alive}"></span>${esc(s.service)}/${esc(s.instance)}</td>` +
          `<td class="num">${s.accepted_total}</td><td class="num ${s.rejected_total ? "bad" : ""}">${s.rejected_total}</td>` +
          `<td class="detail">${detail}</td></tr>`
        );
      })
      .join("");
    this.innerHTML =
      `<p class="signals-line"><b>Signals</b> ${hv.signals_fresh.length}/${hv.signals_total} fresh ${badges || "—"}</p>` +
      `<p><b>Messages rejected</b> <span class="rejected-total ${hv.rejected_total ? "bad" : ""}">${hv.rejected_total}</span>` +
      (hv.superseded_total ? ` <span class="shed">· ${hv.superseded_total} superseded (not errors)</span>` : "") +
      `</p>` +
      `<table class="services"><thead><tr><th>service</th><th>accepted</th><th>rejected</th><th>why</th></tr></thead>` +
      `<tbody>${rows}</tbody></table>`;
  }
}

customElements.define("tla-health", TlaHealth);
