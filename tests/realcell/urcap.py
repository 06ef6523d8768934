"""A stand-in for the Robotiq URCap socket the tests run on loopback: the URCap's ASCII protocol,
fingers that move 40 counts per status read and stop on an object of a given width."""

import socket
import threading

OPEN_M = 0.085


class FakeURCap:
    """Position 0 = open (85 mm), 255 = closed; an object of ``object_m`` stops the fingers."""

    def __init__(self, object_m: float | None):
        self.vars = {"ACT": 0, "STA": 0, "GTO": 0, "POS": 0, "SPE": 0, "FOR": 0, "OBJ": 3, "FLT": 0}
        self.target, self.now, self.object_m, self.log = 0, 0, object_m, []
        self.server = socket.create_server(("127.0.0.1", 0))
        self.port = self.server.getsockname()[1]
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        conn, _ = self.server.accept()
        with conn, conn.makefile("rwb") as f:
            for raw in f:
                f.write((self._answer(raw.decode().split()) + "\n").encode())
                f.flush()

    def _answer(self, words):
        self.log.append(" ".join(words))
        if words[0] == "SET" and len(words) == 3 and words[1] in self.vars:
            self.vars[words[1]] = int(words[2])
            if words[1] == "ACT":
                self.vars["STA"] = 3
            if words[1] == "POS":
                self.target = int(words[2])
            if words[1] == "GTO":
                self.vars["OBJ"] = 0
            return "ack"
        if words[0] == "GET" and words[1] in self.vars:
            if words[1] == "OBJ":
                self._step()
            value = self.now if words[1] == "POS" else self.vars[words[1]]  # where the fingers are
            return f"{words[1]} {value}"
        return "?"

    def _step(self):  # each status read moves the fingers 40 counts towards the target
        if self.vars["OBJ"] != 0:
            return
        pos, tgt = self.now, self.target
        new = min(tgt, pos + 40) if tgt > pos else max(tgt, pos - 40)
        blocked = self.object_m is not None and tgt > pos and (255 - new) / 255 * OPEN_M < self.object_m
        if blocked:
            new = round(255 - self.object_m / OPEN_M * 255)
        self.now = new
        if blocked:
            self.vars["OBJ"] = 2
        elif new == tgt:
            self.vars["OBJ"] = 3

    def close(self):
        self.server.close()
