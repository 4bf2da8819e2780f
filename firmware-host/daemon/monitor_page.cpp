// The monitor page, embedded so the daemon serves it with no files to install. Plain HTML + JS,
// no external resources (the stage network may have no internet).
#include "firmware-host/daemon/monitor_server.hpp"

namespace toonstage::host {

const std::string& monitor_page_html() {
  static const std::string page = R"toonpage(<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>toonstage monitor</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<style>
 body{margin:0;background:#14161c;color:#dde;font:13px/1.35 system-ui,sans-serif}
 header{padding:6px 12px;background:#1d2030;display:flex;gap:18px;align-items:baseline}
 header b{font-size:15px} .ok{color:#7d7} .bad{color:#f77} .warn{color:#fc6}
 main{display:grid;grid-template-columns:minmax(0,3fr) minmax(260px,1fr);gap:10px;padding:10px}
 #views{display:grid;grid-template-columns:2fr 1fr;gap:10px}
 #toon{width:100%;background:#000;display:block} #skel{width:100%;background:#0c0e14;display:block}
 section{background:#1b1e29;border-radius:6px;padding:8px 10px;margin-bottom:10px}
 h2{font-size:13px;margin:0 0 6px;color:#9ab} table{border-collapse:collapse;width:100%}
 td,th{padding:2px 4px;text-align:left;border-bottom:1px solid #262a38} th{color:#9ab;font-weight:normal}
 label{display:flex;justify-content:space-between;gap:6px;margin:3px 0} input[type=range]{flex:1}
 input,select,button{background:#262a38;color:#dde;border:1px solid #39405a;border-radius:4px}
 #delay{font-size:20px} .bar{height:8px;background:#333;border-radius:4px;overflow:hidden;display:flex}
 .bar span{display:block;height:100%}
</style></head><body>
<header><b>toonstage</b><span id="stage">…</span><span id="state">connecting</span>
 <span>frame <span id="frame">–</span></span><span id="rate"></span></header>
<main><div><div id="views">
 <img id="toon" src="/stream.mjpeg" alt="toon view">
 <div><canvas id="skel" width="480" height="540" title="drag a joint to edit its target"></canvas>
  <div>joint edits: <span id="edits">0</span> <button id="clearedits">clear</button>
   <a href="/api/edits.yaml" download="edits.yaml">edits.yaml</a></div></div></div>
 <section><h2>capture → screen</h2><div id="delay">–</div><div id="toondelay">toon: –</div>
  <div class="bar"><span id="bl" style="background:#4f86f7;width:0"></span><span id="bp" style="background:#fc6;width:0"></span><span id="bn" style="background:#7d7;width:0"></span></div>
  <div>blue: filter lookahead L · yellow: pipeline · green: network + browser</div>
  <table id="stages"></table></section></div>
<div>
 <section><h2>devices</h2><table id="devices"></table></section>
 <section><h2>parameters</h2><div id="params"></div>
  <label>token <input id="token" type="password" placeholder="bearer token"></label>
  <div id="perr" class="bad"></div></section>
 <section><h2>recording</h2><label>take <input id="take" placeholder="name (optional)"></label>
  <button id="rec">start</button> <button id="stop">stop</button> <span id="takestate"></span></section>
 <section><h2>queues</h2><table id="queues"></table></section>
</div></main>
<script>
"use strict";
const $=id=>document.getElementById(id);
let skeleton=null, pose=null, frames=0, lastRate=performance.now(), offsetNs=null;
// The token lives in this tab only (sessionStorage): localStorage outlives the tab and any later
// page of the same origin reads it. Copies an older page left in localStorage are removed.
const tok=$("token"); try{localStorage.removeItem("toonstage-token");}catch(e){}
tok.value=sessionStorage.getItem("toonstage-token")||"";
tok.onchange=()=>sessionStorage.setItem("toonstage-token",tok.value);
async function clock(){ // offset between the daemon's CLOCK_MONOTONIC and performance.now()
  const t0=performance.now(); const r=await fetch("/api/clock"); const j=await r.json(); const t1=performance.now();
  offsetNs=j.monotonic_ns-((t0+t1)/2)*1e6;}
clock().catch(()=>{}); setInterval(()=>clock().catch(()=>{}),10000);
const es=new EventSource("/events");
es.addEventListener("skeleton",e=>{skeleton=JSON.parse(e.data);});
es.addEventListener("pose",e=>{pose=JSON.parse(e.data);frames++;$("frame").textContent=pose.frame;showDelay(pose);});
es.addEventListener("toon",e=>{const t=JSON.parse(e.data);if(offsetNs===null||!t.stamps)return;
  const s=t.stamps,ms=(a,b)=>((a-b)/1e6).toFixed(1);
  $("toondelay").textContent="toon: "+ms(s.sent,s.capture)+" ms to the socket (lookahead "+(t.lookahead_ms||0).toFixed(1)+
    " ms, render "+ms(s.rendered,s.solved)+" ms, encode "+ms(s.encoded,s.rendered)+" ms)";});
es.onerror=()=>{$("state").textContent="disconnected";$("state").className="bad";};
function showDelay(p){
  if(offsetNs===null||!p.stamps||!p.stamps.capture)return;
  const now=performance.now()*1e6+offsetNs, total=(now-p.stamps.capture)/1e6;
  const L=p.lookahead_ms||0, pipe=Math.max(0,(p.stamps.sent-p.stamps.capture)/1e6-L), net=Math.max(0,total-L-pipe);
  $("delay").textContent=total.toFixed(1)+" ms (lookahead "+L.toFixed(1)+" ms, pipeline "+pipe.toFixed(1)+" ms)";
  const s=Math.max(total,1); $("bl").style.width=(100*L/s)+"%"; $("bp").style.width=(100*pipe/s)+"%"; $("bn").style.width=(100*net/s)+"%";}
// The skeleton view's projection of the last frame drawn (front view: x right, y up), for picking.
let view=null, drag=null;
function draw(){
  const c=$("skel"), g=c.getContext("2d"); g.fillStyle="#0c0e14"; g.fillRect(0,0,c.width,c.height);
  if(skeleton&&pose&&pose.joints){
    const J=pose.joints; let x0=1e9,x1=-1e9,y0=1e9,y1=-1e9;
    for(const p of J){x0=Math.min(x0,p[0]);x1=Math.max(x1,p[0]);y0=Math.min(y0,p[1]);y1=Math.max(y1,p[1]);}
    const cx=(x0+x1)/2, cy=(y0+y1)/2, sc=0.8*Math.min(c.width,c.height)/Math.max(x1-x0,y1-y0,0.5);
    const X=p=>c.width/2+(p[0]-cx)*sc, Y=p=>c.height/2-(p[1]-cy)*sc;
    if(!drag)view={X,Y,sc,J};
    g.lineWidth=5; g.lineCap="round"; g.strokeStyle="#4f86f7";
    skeleton.parents.forEach((par,i)=>{ if(par<0||!J[i]||!J[par])return; g.beginPath(); g.moveTo(X(J[par]),Y(J[par])); g.lineTo(X(J[i]),Y(J[i])); g.stroke();});
    g.fillStyle="#ffd166"; for(const p of J){g.beginPath();g.arc(X(p),Y(p),4,0,7);g.fill();}
    if(drag){g.strokeStyle="#f55";g.lineWidth=2;g.beginPath();g.moveTo(drag.x0,drag.y0);g.lineTo(drag.x,drag.y);g.stroke();
      g.fillStyle="#f55";g.beginPath();g.arc(drag.x,drag.y,6,0,7);g.fill();}
  }
  requestAnimationFrame(draw);}
requestAnimationFrame(draw);
// Joint editing (paper §5): press on the joint nearest the pointer (within 20 px), drag, release:
// the drag in the view plane becomes that joint's offset, applied to the Laplacian solve live.
const skel=$("skel"), at=e=>{const r=skel.getBoundingClientRect();return [(e.clientX-r.left)*skel.width/r.width,(e.clientY-r.top)*skel.height/r.height];};
skel.onpointerdown=e=>{if(!view||!skeleton)return; const [x,y]=at(e); let best=-1,bd=400;
  view.J.forEach((p,i)=>{const d=(view.X(p)-x)**2+(view.Y(p)-y)**2; if(d<bd){bd=d;best=i;}});
  if(best<0)return; drag={joint:best,x0:view.X(view.J[best]),y0:view.Y(view.J[best]),x,y}; skel.setPointerCapture(e.pointerId);};
skel.onpointermove=e=>{if(!drag)return; [drag.x,drag.y]=at(e);};
skel.onpointerup=async e=>{if(!drag)return; const d=drag; drag=null; [d.x,d.y]=at(e);
  const off=[(d.x-d.x0)/view.sc,-(d.y-d.y0)/view.sc,0]; if(Math.hypot(off[0],off[1])*view.sc<3)return;
  await send("POST","/api/edits",{joint:skeleton.names[d.joint],offset:off}); edits();};
async function edits(){try{const j=await (await fetch("/api/edits")).json(); $("edits").textContent=j.edits.length+": "+j.edits.map(x=>x.joint).join(", ");}catch(e){}}
$("clearedits").onclick=async()=>{await send("DELETE","/api/edits"); edits();}; edits();
function row(cells,th){return "<tr>"+cells.map(c=>th?"<th>"+c+"</th>":"<td>"+c+"</td>").join("")+"</tr>";}
const esc=s=>String(s).replace(/[&<>"]/g,c=>({"&":"&amp;","<":"&lt;",">":"&gt;",'"':"&quot;"}[c]));
async function status(){
  try{const s=await (await fetch("/api/status")).json();
   $("stage").textContent=s.stage; $("state").textContent=s.state; $("state").className=s.state==="running"?"ok":"warn";
   const dt=(performance.now()-lastRate)/1000; $("rate").textContent=(frames/dt).toFixed(0)+" poses/s"; frames=0; lastRate=performance.now();
   $("devices").innerHTML=row(["device","state","fps","drops","errors"],1)+s.devices.map(d=>row([esc(d.name),"<span class="+(d.state==="streaming"||d.state==="running"?"ok":"warn")+">"+esc(d.state)+"</span>",d.fps.toFixed(1),d.drops,d.errors])).join("");
   $("queues").innerHTML=row(["queue","depth","dropped"],1)+s.queues.map(q=>row([esc(q.name),q.depth+"/"+q.capacity,q.dropped])).join("");
   $("stages").innerHTML=row(["stage","p50 ms","p99 ms","p99.9 ms"],1)+s.stages.map(t=>row([esc(t.name),t.p50_ms.toFixed(2),t.p99_ms.toFixed(2),t.p999_ms.toFixed(2)])).join("");
   $("takestate").textContent=(s.recorder.recording?("recording "+s.recorder.take+" ("+s.recorder.frames+" frames)"):"idle")+(s.recorder.finishing||[]).map(f=>"; finishing "+f.take+" "+Math.round(100*f.progress)+"%").join("")+(s.recorder.last_error?"; "+s.recorder.last_error:"");
  }catch(e){$("state").textContent="unreachable";$("state").className="bad";}}
setInterval(status,1000); status();
async function send(method,url,body){
  const r=await fetch(url,{method,headers:{"Content-Type":"application/json","Authorization":"Bearer "+tok.value},body:body===undefined?undefined:JSON.stringify(body)});
  const j=await r.json().catch(()=>({})); $("perr").textContent=r.ok?"":(r.status+": "+(j.error||"")); return j;}
async function params(){
  const p=await (await fetch("/api/params")).json(); const box=$("params"); box.innerHTML="";
  for(const spec of p.schema){
    const v=p.params[spec.key], l=document.createElement("label"); l.title=spec.help; l.append(spec.key+" ");
    let inp;
    if(spec.type==="number"||spec.type==="integer"){inp=document.createElement("input");inp.type="range";inp.min=spec.min;inp.max=spec.max;
      inp.step=spec.type==="integer"?1:(spec.max-spec.min)/200; inp.value=v; const out=document.createElement("span"); out.textContent=v;
      inp.oninput=()=>out.textContent=inp.value; inp.onchange=()=>send("PUT","/api/params",{[spec.key]:Number(inp.value)}); l.append(inp,out);}
    else if(spec.type==="choice"){inp=document.createElement("select"); for(const c of spec.choices){const o=document.createElement("option");o.textContent=c;o.selected=c===v;inp.append(o);}
      inp.onchange=()=>send("PUT","/api/params",{[spec.key]:inp.value}); l.append(inp);}
    else if(spec.type==="boolean"){inp=document.createElement("input");inp.type="checkbox";inp.checked=v;inp.onchange=()=>send("PUT","/api/params",{[spec.key]:inp.checked});l.append(inp);}
    else {inp=document.createElement("input");inp.value=v.join(" ");inp.onchange=()=>send("PUT","/api/params",{[spec.key]:inp.value.trim().split(/\s+/)});l.append(inp);}
    box.append(l);}}
params().catch(()=>{});
$("rec").onclick=()=>send("POST","/api/takes",$("take").value?{name:$("take").value}:{});
$("stop").onclick=()=>send("POST","/api/takes/stop");
</script></body></html>
)toonpage";
  return page;
}

}  // namespace toonstage::host
