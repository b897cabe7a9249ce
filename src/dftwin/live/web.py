"""A minimal browser console for ``dftwin monitor --web HOST:PORT`` (standard library only, no CDN).

``GET /`` the page (plain JavaScript, canvas trends, nothing loaded from elsewhere); ``GET /state``
the monitor's state as JSON (key parameters against their DD references and zone limits, the
correction factors in force, the alarm list, the EDS messages and verdicts, the NE 107 health of
every sensor); ``POST /ack?i=N`` acknowledges alarm N (an ``alarm_acknowledged`` event). Binds to
127.0.0.1 unless told otherwise; several viewers may poll at once. Text from the plant (alarm
messages) is escaped before it reaches the page.
"""

from __future__ import annotations

import asyncio
import json
import math
from collections import deque
from urllib.parse import parse_qs, urlsplit

#: Parameters trended on the page.
KEY_PARAMETERS = ("engine_speed", "charge_air_pressure", "turbocharger_speed", "turbine_inlet_temperature",
                  "max_cylinder_pressure", "brake_power")

_PAGE = """<!doctype html><html lang="en"><head><meta charset="utf-8"><title>dftwin monitor</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<style>
body{font:14px/1.35 system-ui,sans-serif;margin:0;background:#f4f5f7;color:#1b1f24}
header{background:#1f2d3d;color:#fff;padding:8px 14px;display:flex;gap:14px;align-items:center;flex-wrap:wrap}
header h1{font-size:17px;margin:0 10px 0 0}.badge{padding:2px 8px;border-radius:10px;font-weight:600}
.fresh{background:#2e7d32}.stale{background:#c62828}main{padding:10px 14px}
h2{font-size:15px;margin:14px 0 6px}.grid{display:grid;grid-template-columns:repeat(auto-fill,minmax(430px,1fr));gap:8px}
.card{background:#fff;border:1px solid #d5d9de;border-radius:6px;padding:6px 8px}
.card b{font-size:13px}.val{float:right;font-variant-numeric:tabular-nums;font-size:13px}
canvas{width:100%;height:110px;display:block}
table{border-collapse:collapse;background:#fff;font-size:13px}td,th{border:1px solid #d5d9de;padding:3px 7px;text-align:left}
th{background:#e9ecef}.unack td{background:#ffe0e0;font-weight:600}
.ne-normal{background:#e8f5e9}.ne-failure{background:#d32f2f;color:#fff}.ne-check_function{background:#ff9800}
.ne-off_spec{background:#fdd835}.ne-maintenance_required{background:#42a5f5;color:#fff}
.z-warning{color:#b26a00;font-weight:600}.z-alarm,.z-failed{color:#c62828;font-weight:700}.z-excluded{color:#888}
.cols{display:flex;gap:18px;flex-wrap:wrap;align-items:flex-start}.legend{font-size:12px;color:#555}
button{font:inherit;padding:1px 8px}
</style></head>
<body><header><h1>dftwin monitor</h1><span id="src"></span><span id="time"></span><span id="fresh" class="badge"></span>
<span id="cyc"></span><span id="eng"></span></header><main>
<h2>Key parameters</h2><div class="legend">blue: reading; orange: DD reference (healthy engine);
green band: normal zone, yellow: warning zone, at the configured EC limits; x axis: engine time [s]</div>
<div class="grid" id="trends"></div>
<div class="cols"><div><h2>Alarms</h2><table id="alarms"></table></div>
<div><h2>Correction factors in force</h2><div id="cf"></div><h2>EDS messages</h2><ul id="msgs"></ul></div></div>
<h2>Sensors (NAMUR NE 107)</h2><table id="sensors"></table>
<script>
const esc=s=>String(s===null||s===undefined?'':s).replace(/[&<>"']/g,c=>({'&':'&amp;','<':'&lt;','>':'&gt;','"':'&quot;',"'":'&#39;'}[c]));
const fmt=(x,d)=>x===null||x===undefined?'-':(Math.abs(x)>=100?x.toFixed(1):x.toPrecision(d||4));
function band(r,n){return [r*(1-n/2)/(1+n/2),r*(1+n/2)/(1-n/2)];}
function draw(c,tr){const W=c.clientWidth||430,H=c.clientHeight||110;c.width=W;c.height=H;const g=c.getContext('2d');
 const t=tr.time,v=tr.value,r=tr.reference;if(!t.length)return;
 const all=v.concat(r).filter(x=>x!==null);r.forEach(x=>{if(x!==null){all.push(band(x,tr.warning)[0],band(x,tr.warning)[1]);}});
 if(!all.length)return;let lo=Math.min(...all),hi=Math.max(...all);if(hi-lo<1e-9){hi+=1;lo-=1;}
 const L=46,B=16,t0=t[0],t1=Math.max(t[t.length-1],t0+1e-9);const X=x=>L+(x-t0)/(t1-t0)*(W-L-4),Y=y=>H-B-(y-lo)/(hi-lo)*(H-B-4);
 [[tr.warning,'#fff6c4'],[tr.normal,'#dff1df']].forEach(([n,col])=>{g.fillStyle=col;g.beginPath();let up=[],dn=[];
  t.forEach((tt,i)=>{if(r[i]!==null){const b=band(r[i],n);up.push([X(tt),Y(b[1])]);dn.push([X(tt),Y(b[0])]);}});
  if(up.length){g.moveTo(...up[0]);up.forEach(p=>g.lineTo(...p));dn.reverse().forEach(p=>g.lineTo(...p));g.closePath();g.fill();}});
 g.fillStyle='#555';g.font='11px sans-serif';g.fillText(fmt(hi),2,10);g.fillText(fmt(lo),2,H-B);
 g.fillText(t0.toFixed(0),L,H-3);const e=t1.toFixed(0);g.fillText(e,W-4-g.measureText(e).width,H-3);
 g.strokeStyle='#ccc';g.strokeRect(L,4,W-L-4,H-B-4);
 [[r,'#e67e22',1.5],[v,'#1565c0',1.5]].forEach(([s,col,w])=>{g.strokeStyle=col;g.lineWidth=w;g.beginPath();let m=false;
  s.forEach((x,i)=>{if(x===null){m=false;return;}m?g.lineTo(X(t[i]),Y(x)):g.moveTo(X(t[i]),Y(x));m=true;});g.stroke();});}
async function ack(i){await fetch('/ack?i='+i,{method:'POST'});tick();}
const TR={};let NEXT=0;
function merge(s){if(s.first>NEXT){for(const k in TR)delete TR[k];NEXT=s.first;}  // a gap: start again
 const skip=Math.max(0,NEXT-s.first);  // points this page already has (two answers to one request)
 for(const [k,tr] of Object.entries(s.trends)){const o=TR[k]||(TR[k]={time:[],value:[],reference:[]});
  ['time','value','reference'].forEach(f=>{o[f]=o[f].concat(tr[f].slice(skip)).slice(-s.points);});
  o.unit=tr.unit;o.zone=tr.zone;o.normal=tr.normal;o.warning=tr.warning;}
 NEXT=Math.max(NEXT,s.next);}
async function tick(){let s;try{s=await (await fetch('/state?since='+NEXT,{cache:'no-store'})).json();}
 catch(e){const f=document.getElementById('fresh');f.textContent='NO ANSWER FROM MONITOR';f.className='badge stale';return;}
 document.getElementById('src').textContent=s.url;
 document.getElementById('time').textContent='engine time '+(s.time===null?'-':s.time.toFixed(1))+' s';
 const f=document.getElementById('fresh');f.textContent=s.stale?'DATA STALE: EDS not judging':'data fresh';
 f.className='badge '+(s.stale?'stale':'fresh');
 document.getElementById('cyc').textContent='EDS cycles '+s.cycles;
 document.getElementById('eng').textContent='engine: '+s.engine.verdict+' ('+s.engine.health.replace('_',' ')+')';
 if(s.next<NEXT){NEXT=0;for(const k in TR)delete TR[k];return;}  // the monitor restarted: fetch everything again
 merge(s);const T=document.getElementById('trends');
 for(const [k,tr] of Object.entries(TR)){let c=document.getElementById('c_'+k);
  if(!c){const d=document.createElement('div');d.className='card';d.id='card_'+k;
   d.innerHTML='<b>'+esc(k.replace(/_/g,' '))+'</b> ['+esc(tr.unit)+']<span class="val" id="v_'+k+'"></span>';
   c=document.createElement('canvas');c.id='c_'+k;d.appendChild(c);T.appendChild(d);}
  const n=tr.value.length-1;document.getElementById('v_'+k).innerHTML=n<0?'':
   esc(fmt(tr.value[n]))+(tr.reference[n]===null?' / no DD reference':' / ref '+esc(fmt(tr.reference[n])))+
   ' <span class="z-'+esc(tr.zone)+'">'+esc(tr.zone)+'</span>';
  draw(c,tr);}
 const cf=Object.entries(s.correction_factors);
 document.getElementById('cf').innerHTML=cf.length?'<table><tr><th>sensor</th><th>CF [-]</th></tr>'+
  cf.map(([k,v])=>'<tr><td>'+esc(k)+'</td><td>'+v.toFixed(4)+'</td></tr>').join('')+'</table>':'none';
 document.getElementById('alarms').innerHTML='<tr><th>time [s]</th><th>signal</th><th>message</th><th></th></tr>'+
  (s.alarms.length?s.alarms.map((a,i)=>'<tr class="'+(a.acknowledged?'acked':'unack')+'" data-i="'+i+'"><td>'+
   (a.time===null?'':a.time.toFixed(1))+'</td><td>'+esc(a.signal)+'</td><td>'+esc(a.message)+'</td><td>'+
   (a.acknowledged?'acknowledged':'<button onclick="ack('+i+')">acknowledge</button>')+'</td></tr>').join('')
   :'<tr><td colspan="4">no alarms</td></tr>');
 document.getElementById('msgs').innerHTML=s.messages.slice(-12).map(m=>'<li>'+m.time.toFixed(1)+' s: '+esc(m.text)+'</li>').join('');
 document.getElementById('sensors').innerHTML='<tr><th>sensor</th><th>NE 107</th><th>EDS verdict</th><th>zone</th><th>CF [-]</th></tr>'+
  Object.entries(s.sensors).map(([k,d])=>'<tr><td>'+esc(k)+'</td><td class="ne-'+esc(d.health)+'">'+esc(d.health.replace('_',' '))+
   '</td><td>'+esc(d.verdict)+'</td><td class="z-'+esc(d.zone)+'">'+esc(d.zone||'-')+'</td><td>'+
   d.correction_factor.toFixed(4)+'</td></tr>').join('');
 document.body.dataset.cycles=s.cycles;
 const sh=(window._shown=window._shown||[]);sh.push([s.time,Date.now()]);if(sh.length>5000)sh.shift();}
let busy=false;setInterval(async()=>{if(busy)return;busy=true;try{await tick();}finally{busy=false;}},250);
</script></main></body></html>"""


def _num(x):
    try:
        x = float(x)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


class Console:
    """The console of one :class:`dftwin.live.client.Monitor` (call :meth:`sample` each EDS cycle)."""

    def __init__(self, monitor, host: str = "127.0.0.1", port: int = 8080, points: int = 600) -> None:
        from .nodes import unit_of

        self.mon, self.host, self.port = monitor, host, port
        self.times: deque = deque(maxlen=points)
        self.trend = {k: (deque(maxlen=points), deque(maxlen=points)) for k in KEY_PARAMETERS}
        self.units = {k: unit_of(k) for k in KEY_PARAMETERS}
        self.points = points
        self.samples = 0  # samples taken since the start (the index of the next one)
        self.acked: set[int] = set()
        self._server = None

    def sample(self) -> None:
        """Store this EDS cycle's readings and references (called by the monitor)."""
        ref = self.mon.eds.reference or {}
        self.samples += 1
        self.times.append(_num(self.mon.engine_time))
        for k, (v, r) in self.trend.items():
            v.append(_num(self.mon._value(f"reading:{k}")))
            r.append(_num(ref.get(k)))

    def _limits(self, name: str) -> tuple[float | None, float | None]:
        eds = self.mon.eds
        i = eds.index.get(name)
        if i is None:
            return None, None
        return _num(eds._normal[i]), _num(eds._warning[i])

    def state(self, since: int = 0) -> dict:
        """The JSON of ``GET /state?since=N``: the trend samples from index ``N`` on (all kept when
        ``N`` is 0 or older than the oldest kept; ``first`` says where the returned ones start)."""
        from .publish import verdict_state

        m = self.mon
        vs = verdict_state(m)
        zones = {k: p["zone"] for k, p in vs["parameters"].items()}
        oldest = self.samples - len(self.times)
        first = min(max(int(since), oldest), self.samples)
        skip = first - oldest
        times = list(self.times)[skip:]
        trends = {}
        for k, (v, r) in self.trend.items():
            n, w = self._limits(k)
            trends[k] = {"unit": self.units[k], "time": times, "value": list(v)[skip:], "reference": list(r)[skip:],
                         "zone": zones.get(k, ""), "normal": n, "warning": w}
        return {
            "url": m.url, "time": _num(m.engine_time), "stale": bool(m.stale), "cycles": m.cycles,
            "first": first, "next": self.samples, "points": self.points,
            "trends": trends, "correction_factors": dict(m.eds.correction_factors),
            "engine": {"verdict": vs["engine"]["verdict"], "health": vs["engine"]["health"]},
            "sensors": {s: {**d, "zone": zones.get(s, "")} for s, d in vs["sensors"].items()},
            "alarms": [{**a, "time": _num(a.get("time")), "acknowledged": i in self.acked} for i, a in enumerate(m.alarms)],
            "messages": [{"time": _num(x.get("time")) or 0.0, "text": str(x.get("text", x.get("message", "")))}
                         for x in m.eds.messages[-50:]],
        }

    async def _handle(self, reader, writer) -> None:
        try:
            head = await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), 5)
            method, target, _ = head.split(b"\r\n", 1)[0].decode("latin-1").split(" ", 2)
            url = urlsplit(target)
            if method == "GET" and url.path == "/":
                body, ctype, code = _PAGE.encode(), "text/html; charset=utf-8", "200 OK"
            elif method == "GET" and url.path == "/state":
                since = int(parse_qs(url.query).get("since", ["0"])[0])
                body, ctype, code = json.dumps(self.state(since), allow_nan=False).encode(), "application/json", "200 OK"
            elif method == "POST" and url.path == "/ack":
                i = int(parse_qs(url.query).get("i", ["-1"])[0])
                ok = 0 <= i < len(self.mon.alarms)
                if ok:
                    self.acked.add(i)
                    self.mon._note("alarm_acknowledged", "info", f"alarm {i} acknowledged on the console")
                body, ctype, code = b"{}", "application/json", "200 OK" if ok else "404 Not Found"
            else:
                body, ctype, code = b"not found", "text/plain", "404 Not Found"
            writer.write(f"HTTP/1.1 {code}\r\nContent-Type: {ctype}\r\nContent-Length: {len(body)}\r\n"
                         "Cache-Control: no-store\r\nConnection: close\r\n\r\n".encode() + body)
            await writer.drain()
        except (asyncio.IncompleteReadError, asyncio.TimeoutError, ValueError, ConnectionError):
            pass
        finally:
            writer.close()

    async def start(self) -> None:
        self._server = await asyncio.start_server(self._handle, self.host, self.port)

    async def stop(self) -> None:
        if self._server is not None:
            self._server.close()
            await self._server.wait_closed()
