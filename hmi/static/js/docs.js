// /docs: the HMI's OpenAPI document (/openapi.json) listed without any third-party assets,
// so it works offline.

function esc(text) {
  return String(text ?? "").replace(/[&<>"']/g, (c) => `&#${c.charCodeAt(0)};`);
}

function refName(schema) {
  if (!schema) return "";
  if (schema.$ref) return schema.$ref.split("/").pop();
  if (schema.type === "array") return `${refName(schema.items)}[]`;
  return schema.type ?? "";
}

const spec = await (await fetch("/openapi.json")).json();
document.querySelector("#title").textContent = `${spec.info.title} ${spec.info.version}`;
const out = [];
for (const [path, ops] of Object.entries(spec.paths)) {
  for (const [method, op] of Object.entries(ops)) {
    const params = (op.parameters ?? []).map((p) => `<code>${esc(p.name)}</code> (${esc(p.in)})`).join(", ");
    const responses = Object.entries(op.responses ?? {})
      .map(([code, r]) => `${esc(code)} ${esc(refName(r.content?.["application/json"]?.schema))} ${esc(r.description)}`)
      .join("; ");
    out.push(
      `<section class="op"><h3><span class="method">${esc(method.toUpperCase())}</span> <code>${esc(path)}</code></h3>` +
        `<p>${esc(op.summary)}</p><p>${esc(op.description)}</p>` +
        (params ? `<p>Parameters: ${params}</p>` : "") +
        `<p>Responses: ${responses}</p></section>`,
    );
  }
}
const schemas = Object.entries(spec.components?.schemas ?? {})
  .map(([name, s]) => {
    const fields = Object.entries(s.properties ?? {})
      .map(([f, p]) => `<li><code>${esc(f)}</code> ${esc(refName(p) || (p.anyOf ?? []).map(refName).join(" | "))} ${esc(p.description)}</li>`)
      .join("");
    return `<details><summary>${esc(name)}</summary><p>${esc(s.description)}</p><ul>${fields}</ul></details>`;
  })
  .join("");
document.querySelector("#ops").innerHTML = out.join("");
document.querySelector("#schemas").innerHTML = schemas;
